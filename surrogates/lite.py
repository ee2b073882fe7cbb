"""Numpy-only queries of an exported deep ensemble (and feasibility classifier).

``DeepEnsemble.export_lite(path, classifier=...)`` writes the weights, the output scaling, the
variance scale and the design box to one ``.npz``; :class:`LiteModel` loads it and evaluates the
same tanh MLPs with numpy. Importing this module does not import torch, so a command-line
what-if answers in a fraction of a second; the answers equal the torch model's to rounding
(checked in the tests).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .box import DesignBox, SurrogateError

__all__ = ["LiteModel", "write_lite"]


def _forward(weights, biases, U):
    h = np.broadcast_to(2.0 * U - 1.0, (weights[0].shape[0],) + U.shape)
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        h = h @ w + b
        if i < len(weights) - 1:
            h = np.tanh(h)
    return h[..., 0]


def _layers(state: dict) -> tuple[list, list]:
    n = len([k for k in state if k.startswith("weights.")])
    return ([np.asarray(state[f"weights.{i}"]) for i in range(n)],
            [np.asarray(state[f"biases.{i}"]) for i in range(n)])


def write_lite(path, box: DesignBox, regressor_state: dict, y_mean: float, y_std: float,
               scale: float, classifier_state: dict | None = None,
               classifier_constant: float | None = None, meta: dict | None = None) -> Path:
    path = Path(path)
    arrays = {f"reg.{k}": v for k, v in regressor_state.items()}
    if classifier_state is not None:
        arrays.update({f"clf.{k}": v for k, v in classifier_state.items()})
    header = {"box": box.to_dict(), "y_mean": y_mean, "y_std": y_std, "scale": scale,
              "classifier_constant": classifier_constant, "meta": meta or {}}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, header=np.array(json.dumps(header, default=str)), **arrays)
    tmp.replace(path)
    return path


class LiteModel:
    """Mean, std and feasibility probability of an exported ensemble, with numpy alone."""

    def __init__(self, path):
        path = Path(path)
        if not path.is_file():
            raise SurrogateError(f"surrogate file {str(path)!r} does not exist")
        head = path.read_bytes()[:2]
        if head[:1] == b"\x80":
            raise SurrogateError(f"surrogate file {str(path)!r} is a Python pickle; chicane does "
                                 "not load pickles (loading one runs whatever code it holds)")
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                reg = {k[4:]: data[k] for k in data.files if k.startswith("reg.")}
                clf = {k[4:]: data[k] for k in data.files if k.startswith("clf.")}
        except (ValueError, KeyError, OSError, json.JSONDecodeError) as exc:
            raise SurrogateError(f"surrogate file {str(path)!r} is not a readable numpy-only "
                                 f"export: {exc}") from None
        self.box = DesignBox.from_dict(header["box"])
        self.y_mean, self.y_std, self.scale = header["y_mean"], header["y_std"], header["scale"]
        self.meta = header.get("meta", {})
        self._reg = _layers(reg)
        self._clf = _layers(clf) if clf else None
        self._const = header.get("classifier_constant")

    def predict(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mean, std, p_feasible)`` at physical designs ``X`` (dict, DataFrame or array)."""
        U = self.box.to_unit(X)
        m = _forward(*self._reg, U) * self.y_std + self.y_mean
        mean, std = m.mean(axis=0), self.scale * m.std(axis=0, ddof=1)
        if self._clf is not None:
            p = (1.0 / (1.0 + np.exp(-_forward(*self._clf, U)))).mean(axis=0)
        else:
            p = np.full(len(U), 1.0 if self._const is None else float(self._const))
        return mean, std, p
