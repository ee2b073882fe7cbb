"""chicane.fullmodel: physics of the 14-DOF race car and the minimum-lap-time problem.

This package imports nothing else of chicane. Physics (tire, vehicle parameters) lives apart
from the problem and its transcription. Public names are loaded on first use
(``lazy_loader.attach``, PEP 562), so that ``import fullmodel.errors`` (used by every command
line path) does not pay for CasADi.
"""

from __future__ import annotations

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submodules=["fastest_lap", "tire", "vehicle"],
    submod_attrs={
        "vehicle": ["load_vehicle", "apply_design", "check_design_value", "design_variable",
                    "CATALOGUE"],
        "errors": ["ChicaneError", "TireFileError", "TireInputError", "UnknownNameError",
                   "VehicleError"],
        "model": ["VehicleModel", "STATE_NAMES", "CONTROL_NAMES", "SIGNAL_NAMES", "ModelOptions"],
        "powertrain": ["powertrain_mass"],
        "simulation": ["simulate", "static_equilibrium", "MANEUVERS", "Maneuver"],
        "laptime": ["LapTimeProblem", "LapTimeResult"],
        "qss": ["qss_lap"],
        "track": ["Track", "load_track"],
    },
)
