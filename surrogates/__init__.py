"""chicane.surrogates: learned models of solve results over a design box.

Knows nothing of vehicles: it learns from a table (a pandas DataFrame with one column per design
variable and outcome columns) and a :class:`DesignBox`. The default model is a torch deep
ensemble (:class:`DeepEnsemble`), trained on values and, when the table has them, gradients;
:class:`FeasibilityClassifier` gives the probability that a design solves and is feasible;
scikit-learn baselines share the interface; :func:`cross_validate` scores any of them.
:mod:`surrogates.lite` answers queries of an exported ensemble with numpy alone (no torch
import: a command-line what-if in a fraction of a second). Names load on first use (PEP 562).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Surrogate": "surrogates.base",
    "one_torch_thread": "surrogates.base",
    "GaussianProcessSurrogate": "surrogates.baselines",
    "GradientBoostingSurrogate": "surrogates.baselines",
    "DesignBox": "surrogates.box",
    "SurrogateError": "surrogates.box",
    "Variable": "surrogates.box",
    "DeepEnsemble": "surrogates.ensemble",
    "FeasibilityClassifier": "surrogates.ensemble",
    "load": "surrogates.io",
    "registry": "surrogates.io",
    "gradient_column": "surrogates.table",
    "CVReport": "surrogates.validation",
    "cross_validate": "surrogates.validation",
    "metrics": "surrogates.validation",
    "LiteModel": "surrogates.lite",
    "GradientGP": "surrogates.gek",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'surrogates' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
