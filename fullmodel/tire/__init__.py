"""Tire models: the Magic Formula (MF 5.2 / PAC2002 and MF 6.1) read from ``.tir`` files, and
fastest-lap's simple Pacejka tire (:mod:`fullmodel.tire.simple`)."""

from pathlib import Path

from fullmodel.tire.equations import (
    DEFAULT_REGULARISATION,
    OUTPUT_NAMES,
    Regularisation,
    magic_formula_expressions,
)
from fullmodel.tire.model import FORCE_NAMES, INPUT_NAMES, MagicFormula, TireModel
from fullmodel.tire.parameters import TireParameters, detect_version, parameters_from_tir
from fullmodel.tire.simple import SimplePacejka, SimplePacejkaParameters
from fullmodel.tire.tirfile import TirEntry, TirFile, read_tir

__all__ = [
    "TireModel",
    "MagicFormula",
    "SimplePacejka",
    "SimplePacejkaParameters",
    "load_tire",
    "TireParameters",
    "TirFile",
    "TirEntry",
    "Regularisation",
    "read_tir",
    "parameters_from_tir",
    "detect_version",
    "magic_formula_expressions",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "FORCE_NAMES",
]


def load_tire(spec, regularisation: Regularisation | None = None) -> TireModel:
    """The tire model a vehicle names: a ``.tir`` path gives the Magic Formula (with the
    guards ``regularisation``, default MF-Tyre's own), a :class:`SimplePacejkaParameters` the
    simple Pacejka tire."""
    if isinstance(spec, SimplePacejkaParameters):
        return SimplePacejka(spec)
    return MagicFormula.from_tir(
        Path(spec), regularisation=regularisation or DEFAULT_REGULARISATION
    )
