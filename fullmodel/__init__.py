"""chicane.fullmodel: physics of the 14-DOF race car and the minimum-lap-time problem.

This package imports nothing else of chicane. Physics (tire, vehicle parameters) lives apart
from the problem and its transcription. Public names are loaded on first use (PEP 562), so
that ``import fullmodel.errors`` (used by every command line path) does not pay for CasADi.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "tire": "fullmodel.tire",
    "vehicle": "fullmodel.vehicle",
    "load_vehicle": "fullmodel.vehicle",
    "apply_design": "fullmodel.vehicle",
    "check_design_value": "fullmodel.vehicle",
    "design_variable": "fullmodel.vehicle",
    "CATALOGUE": "fullmodel.vehicle",
    "ChicaneError": "fullmodel.errors",
    "TireFileError": "fullmodel.errors",
    "TireInputError": "fullmodel.errors",
    "UnknownNameError": "fullmodel.errors",
    "VehicleError": "fullmodel.errors",
    "VehicleModel": "fullmodel.model",
    "STATE_NAMES": "fullmodel.model",
    "CONTROL_NAMES": "fullmodel.model",
    "SIGNAL_NAMES": "fullmodel.model",
    "powertrain_mass": "fullmodel.powertrain",
    "simulate": "fullmodel.simulation",
    "static_equilibrium": "fullmodel.simulation",
    "MANEUVERS": "fullmodel.simulation",
    "Maneuver": "fullmodel.simulation",
    "LapTimeProblem": "fullmodel.laptime",
    "LapTimeResult": "fullmodel.laptime",
    "qss_lap": "fullmodel.qss",
    "Track": "fullmodel.track",
    "load_track": "fullmodel.track",
    "fastest_lap": "fullmodel.fastest_lap",
    "ModelOptions": "fullmodel.model",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'fullmodel' has no attribute {name!r}")
    mod = importlib.import_module(module)
    value = mod if module == f"fullmodel.{name}" else getattr(mod, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
