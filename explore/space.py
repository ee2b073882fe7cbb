"""Search spaces: ``{name: (low, high)}``, ``(low, high, "log")`` or Optuna distributions."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from optuna.distributions import (
    BaseDistribution,
    FloatDistribution,
    IntDistribution,
)

from surrogates import DesignBox, Variable

from .errors import ExploreError

__all__ = ["as_distributions", "numeric_box", "params_from_unit", "sobol_points"]


def as_distributions(space: Mapping) -> dict[str, BaseDistribution]:
    """Validate ``space`` and return Optuna distributions, in the given order."""
    if not isinstance(space, Mapping) or not space:
        raise ExploreError(f"space must be a non-empty dict of name -> (low, high), got {space!r}")
    out: dict[str, BaseDistribution] = {}
    for name, spec in space.items():
        if isinstance(spec, BaseDistribution):
            if isinstance(spec, (FloatDistribution, IntDistribution)) and not spec.low < spec.high:
                raise ExploreError(f"space {name!r}: `low < high` must hold, but got "
                                   f"low={spec.low}, high={spec.high}")
            out[name] = spec
            continue
        log = False
        if isinstance(spec, (tuple, list)) and len(spec) == 3 and spec[2] in ("log", "linear"):
            log, spec = spec[2] == "log", spec[:2]
        try:
            low, high = (float(v) for v in spec)
        except (TypeError, ValueError):
            raise ExploreError(f"space {name!r}: expected (low, high), (low, high, 'log') or an "
                               f"Optuna distribution, but got {spec!r}") from None
        if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
            raise ExploreError(f"space {name!r}: `low < high` (finite) must hold, but got "
                               f"low={low}, high={high}")
        if log and low <= 0:
            raise ExploreError(f"space {name!r}: a log range needs low > 0, but got low={low}")
        out[name] = FloatDistribution(low, high, log=log)
    return out


def numeric_box(distributions: Mapping[str, BaseDistribution]) -> DesignBox:
    """The float and int variables as a :class:`surrogates.DesignBox` (categoricals left out)."""
    vs = [Variable(n, float(d.low), float(d.high), bool(d.log))
          for n, d in distributions.items() if isinstance(d, (FloatDistribution, IntDistribution))]
    if not vs:
        raise ExploreError("space has no numeric variable for the surrogate to model")
    return DesignBox(vs)


def sobol_points(n: int, dim: int, seed: int | None) -> np.ndarray:
    """The first ``n`` (at least 32) points of the scrambled Sobol sequence in ``dim``
    dimensions keyed by ``seed``: the start-up design of the samplers that take one (the same
    points in every worker of a campaign, indexed by trial number)."""
    from scipy.stats import qmc

    m = max(5, int(math.ceil(math.log2(max(n, 1)))))
    return qmc.Sobol(d=dim, scramble=True, seed=seed).random_base2(m)


def is_numeric(d: BaseDistribution) -> bool:
    return isinstance(d, (FloatDistribution, IntDistribution))


def params_from_unit(u: np.ndarray, box: DesignBox, distributions) -> dict:
    """The params of the unit-box point ``u`` (clipped into the box): int variables rounded to
    their step, floats clipped to their range."""
    x = box.from_unit(np.clip(u, 0.0, 1.0))
    out = {}
    for name, val in zip(box.names, x, strict=True):
        d = distributions[name]
        if isinstance(d, IntDistribution):
            val = int(np.clip(round((val - d.low) / d.step) * d.step + d.low, d.low, d.high))
        else:
            val = float(np.clip(val, d.low, d.high))
        out[name] = val
    return out
