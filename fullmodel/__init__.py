"""chicane.fullmodel: physics of the 14-DOF race car and the minimum-lap-time problem.

This package imports nothing else of chicane. Physics (tire, vehicle parameters) lives apart
from the problem and its transcription.
"""

from fullmodel import tire, vehicle
from fullmodel.errors import (
    ChicaneError,
    TireFileError,
    TireInputError,
    UnknownNameError,
    VehicleError,
)
from fullmodel.vehicle import CATALOGUE, apply_design, design_variable, load_vehicle

__all__ = [
    "tire",
    "vehicle",
    "load_vehicle",
    "apply_design",
    "design_variable",
    "CATALOGUE",
    "ChicaneError",
    "TireFileError",
    "TireInputError",
    "UnknownNameError",
    "VehicleError",
]

from fullmodel.model import CONTROL_NAMES, SIGNAL_NAMES, STATE_NAMES, VehicleModel  # noqa: E402
from fullmodel.powertrain import powertrain_mass  # noqa: E402
from fullmodel.simulation import MANEUVERS, Maneuver, simulate, static_equilibrium  # noqa: E402

__all__ += [
    "VehicleModel",
    "STATE_NAMES",
    "CONTROL_NAMES",
    "SIGNAL_NAMES",
    "powertrain_mass",
    "simulate",
    "static_equilibrium",
    "MANEUVERS",
    "Maneuver",
]

from fullmodel.laptime import LapTimeProblem, LapTimeResult  # noqa: E402
from fullmodel.qss import qss_lap  # noqa: E402
from fullmodel.track import Track, load_track  # noqa: E402

__all__ += ["LapTimeProblem", "LapTimeResult", "qss_lap", "Track", "load_track"]
