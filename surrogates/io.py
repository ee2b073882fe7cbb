"""Saving and loading surrogates with the metadata that says what they were trained on.

A saved model is one file (pickle of plain data: numpy arrays, numbers, strings, and for the
scikit-learn baselines the fitted estimators) plus a human-readable ``.json`` sidecar with the
same metadata. Load only files you or your campaign wrote: unpickling runs code.
"""

from __future__ import annotations

import json
import pickle
from importlib import metadata as importlib_metadata
from pathlib import Path

import sklearn
import torch

from .box import DesignBox, SurrogateError

__all__ = ["save_model", "load"]

FORMAT = "chicane-surrogate/1"


def _version() -> str:
    try:
        return importlib_metadata.version("chicane")
    except importlib_metadata.PackageNotFoundError:  # pragma: no cover - not installed
        return "unknown"


def _registry() -> dict:
    from .baselines import GaussianProcessSurrogate, GradientBoostingSurrogate
    from .ensemble import DeepEnsemble, FeasibilityClassifier

    return {c.kind: c for c in (DeepEnsemble, FeasibilityClassifier, GaussianProcessSurrogate,
                                GradientBoostingSurrogate)}


def save_model(model, path, *, validation: dict | None = None) -> Path:
    path = Path(path)
    meta = {
        "format": FORMAT,
        "kind": model.kind,
        "box": model.box.to_dict(),
        "target": getattr(model, "target", None),
        "gradients": getattr(model, "gradients", None),
        "feasible_column": getattr(model, "feasible_column", getattr(model, "column", None)),
        "params": model.params,
        "training": dict(model.metadata),
        "validation": validation or {},
        "versions": {"chicane": _version(), "torch": torch.__version__,
                     "scikit-learn": sklearn.__version__},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump({"meta": meta, "state": model._state()}, fh, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(path)  # atomic: a crash never leaves a half-written model under the real name
    path.with_name(path.name + ".json").write_text(json.dumps(meta, indent=2, default=str))
    return path


def load(path, *, box: DesignBox | None = None):
    """Load a model saved by ``save``. With ``box``, refuse a model trained for another box."""
    path = Path(path)
    if not path.is_file():
        raise SurrogateError(f"surrogate file {str(path)!r} does not exist")
    try:
        with open(path, "rb") as fh:
            payload = pickle.load(fh)
        meta = payload["meta"]
    except Exception as exc:  # noqa: BLE001 - any unpickling problem is a bad file
        raise SurrogateError(
            f"surrogate file {str(path)!r} is not a chicane surrogate: {exc}") from None
    if meta.get("format") != FORMAT:
        raise SurrogateError(
            f"surrogate file {str(path)!r} has format {meta.get('format')!r}, expected {FORMAT!r}")
    saved = DesignBox.from_dict(meta["box"])
    if box is not None and saved != box:
        raise SurrogateError(
            f"surrogate {str(path)!r} was trained for another design box: "
            + "; ".join(saved.differences(box)))
    cls = _registry()[meta["kind"]]
    if meta["kind"] == "feasibility-classifier":
        model = cls(saved, column=meta["feasible_column"], **meta["params"])
    else:
        model = cls(saved, target=meta["target"], gradients=meta["gradients"],
                    feasible_column=meta["feasible_column"], **meta["params"])
    model._set_state(payload["state"])
    model.metadata = dict(meta["training"])
    model.validation = dict(meta["validation"])
    model.versions = dict(meta["versions"])
    return model
