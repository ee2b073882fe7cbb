"""chicane.surrogates: learned models of solve results over a design box.

Knows nothing of vehicles: it learns from a table (a pandas DataFrame with one column per
design variable and outcome columns) and a :class:`DesignBox`. The default model is a torch
deep ensemble (:class:`DeepEnsemble`), trained on values and, when the table has them,
gradients; :class:`FeasibilityClassifier` gives the probability that a design solves and is
feasible; scikit-learn baselines share the interface; :func:`cross_validate` scores any of
them. :mod:`surrogates.lite` answers queries of an exported ensemble with numpy alone (no torch
import: a command-line what-if in a fraction of a second). Names load on first use
(``lazy_loader.attach``, PEP 562).
"""

from __future__ import annotations

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "base": ["Surrogate", "one_torch_thread"],
        "baselines": ["GaussianProcessSurrogate", "GradientBoostingSurrogate"],
        "box": ["DesignBox", "SurrogateError", "Variable"],
        "ensemble": ["DeepEnsemble", "FeasibilityClassifier"],
        "io": ["load", "registry"],
        "table": ["gradient_column"],
        "validation": ["CVReport", "cross_validate", "metrics"],
        "lite": ["LiteModel"],
        "gek": ["GradientGP"],
    },
)
