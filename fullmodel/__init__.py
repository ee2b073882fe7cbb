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
