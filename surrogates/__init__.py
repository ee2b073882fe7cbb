"""chicane.surrogates: learned models of solve results over a design box.

Knows nothing of vehicles: it learns from a table (a pandas DataFrame with one column per design
variable and outcome columns) and a :class:`DesignBox`. The default model is a torch deep
ensemble (:class:`DeepEnsemble`), trained on values and, when the table has them, gradients;
:class:`FeasibilityClassifier` gives the probability that a design solves and is feasible;
scikit-learn baselines share the interface; :func:`cross_validate` scores any of them.
"""

from .base import Surrogate
from .baselines import GaussianProcessSurrogate, GradientBoostingSurrogate
from .box import DesignBox, SurrogateError, Variable
from .ensemble import DeepEnsemble, FeasibilityClassifier
from .io import load
from .table import gradient_column
from .validation import CVReport, cross_validate, metrics

__all__ = [
    "CVReport",
    "DeepEnsemble",
    "DesignBox",
    "FeasibilityClassifier",
    "GaussianProcessSurrogate",
    "GradientBoostingSurrogate",
    "Surrogate",
    "SurrogateError",
    "Variable",
    "cross_validate",
    "gradient_column",
    "load",
    "metrics",
]
