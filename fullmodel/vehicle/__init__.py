"""Vehicle parameters (one frozen dataclass per subsystem), presets and the design catalogue."""

from fullmodel.vehicle.design import (
    CATALOGUE,
    PAPER_EQ70,
    DesignVariable,
    apply_design,
    design_values,
    design_variable,
)
from fullmodel.vehicle.parameters import (
    CORNERS,
    MOUNTINGS,
    Aerodynamics,
    AntiRollBar,
    AxleKinematics,
    AxlePowertrain,
    AxleSuspension,
    AxleTires,
    Geometry,
    KinematicTable,
    MassProperties,
    MotorAndGearbox,
    Powertrain,
    Vehicle,
)
from fullmodel.vehicle.presets import kinematics_from_gains, load_vehicle, preset_names

__all__ = [
    "CATALOGUE",
    "PAPER_EQ70",
    "DesignVariable",
    "apply_design",
    "design_values",
    "design_variable",
    "CORNERS",
    "MOUNTINGS",
    "Aerodynamics",
    "AntiRollBar",
    "AxleKinematics",
    "AxlePowertrain",
    "AxleSuspension",
    "AxleTires",
    "Geometry",
    "KinematicTable",
    "MassProperties",
    "MotorAndGearbox",
    "Powertrain",
    "Vehicle",
    "kinematics_from_gains",
    "load_vehicle",
    "preset_names",
]
