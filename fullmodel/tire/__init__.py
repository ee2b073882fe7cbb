"""Magic Formula tire model (MF 5.2 / PAC2002 and MF 6.1) read from ``.tir`` files."""

from fullmodel.tire.equations import OUTPUT_NAMES, Regularisation, magic_formula_expressions
from fullmodel.tire.model import FORCE_NAMES, INPUT_NAMES, MagicFormula
from fullmodel.tire.parameters import TireParameters, detect_version, parameters_from_tir
from fullmodel.tire.tirfile import TirEntry, TirFile, read_tir

__all__ = [
    "MagicFormula",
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
