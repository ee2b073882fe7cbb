"""chicane.fullmodel: physics of the 14-DOF race car and the minimum-lap-time problem.

This package imports nothing else of chicane. Physics (tire, vehicle parameters) lives apart
from the problem and its transcription.
"""

from fullmodel import tire
from fullmodel.errors import (
    ChicaneError,
    TireFileError,
    TireInputError,
    UnknownNameError,
    VehicleError,
)

__all__ = [
    "tire",
    "ChicaneError",
    "TireFileError",
    "TireInputError",
    "UnknownNameError",
    "VehicleError",
]
