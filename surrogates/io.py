"""Saving and loading surrogates: numbers and JSON only, nothing that can run code.

A saved model is one ``.npz`` file (numpy's zip of ``.npy`` arrays) holding every array of the
model's state and a JSON header (format, kind, design box, settings, training metadata,
cross-validation, versions, and the state's scalars), plus a human-readable ``.json`` sidecar
with the same header. Loading uses ``numpy.load(..., allow_pickle=False)`` and ``json``: a file
from someone else can hold wrong numbers, never code. A pickle (the format before
``chicane-surrogate/2``) is recognised by its first byte and refused with a message that says so.

What is stored per kind is the model's own ``_state()``: network weights for the torch models,
the Cholesky factor and weights for the gradient-enhanced GP, and for the scikit-learn baselines
(whose fitted estimators are Python objects) the training table, the fitted kernel
hyperparameters and the seed, from which ``_set_state`` rebuilds the same estimator.

Every class with a ``kind`` that derives from :class:`Persistent` is registered when its module
is imported; :func:`load` imports every module of the package first, so a new model kind
cannot be forgotten by the loader.
"""

from __future__ import annotations

import importlib
import io
import json
import pkgutil
import zipfile
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from .box import DesignBox, SurrogateError

__all__ = ["save_model", "load", "Persistent", "registry"]

FORMAT = "chicane-surrogate/2"
_REGISTRY: dict[str, type] = {}
_SEP = "/"


class Persistent:
    """Mixin of every model that :func:`save_model` writes and :func:`load` reads back.

    A subclass with its own ``kind`` is registered by that name; it implements ``_state()``
    (a nested dict of numpy arrays, numbers, strings, booleans and None) and
    ``_set_state(state)``.
    """

    kind: str | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        kind = cls.__dict__.get("kind")
        if kind is not None:
            if kind in _REGISTRY and _REGISTRY[kind].__qualname__ != cls.__qualname__:
                raise TypeError(f"surrogate kind {kind!r} registered twice: "
                                f"{_REGISTRY[kind].__qualname__} and {cls.__qualname__}")
            _REGISTRY[kind] = cls


def registry() -> dict[str, type]:
    """Every model kind of the package, by name (imports every module of the package)."""
    pkg = importlib.import_module(__package__)
    for mod in pkgutil.iter_modules(pkg.__path__):
        importlib.import_module(f"{__package__}.{mod.name}")
    return dict(_REGISTRY)


def _version() -> str:
    try:
        return importlib_metadata.version("chicane")
    except importlib_metadata.PackageNotFoundError:  # pragma: no cover - not installed
        return "unknown"


def _flatten(state, prefix: str, arrays: dict, scalars: dict) -> None:
    if isinstance(state, dict):
        if not state:
            scalars[prefix] = {}
        for key, value in state.items():
            key = str(key)
            if _SEP in key:
                raise SurrogateError(f"state key {key!r} contains {_SEP!r}")
            _flatten(value, f"{prefix}{_SEP}{key}" if prefix else key, arrays, scalars)
    elif isinstance(state, np.ndarray):
        if state.dtype == object:
            raise SurrogateError(f"state {prefix!r} is an object array: not storable safely")
        arrays[prefix] = state
    elif state is None or isinstance(state, (bool, int, float, str, np.floating, np.integer,
                                             np.bool_)):
        scalars[prefix] = state.item() if isinstance(state, np.generic) else state
    elif isinstance(state, (list, tuple)) and all(
            isinstance(v, (bool, int, float, str)) or v is None for v in state):
        scalars[prefix] = list(state)
    else:
        raise SurrogateError(f"state {prefix!r} of type {type(state).__name__} is not an array "
                             "or a JSON value")


def _unflatten(arrays: dict, scalars: dict) -> dict:
    out: dict = {}
    for key, value in [*scalars.items(), *arrays.items()]:
        node, parts = out, key.split(_SEP)
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def save_model(model, path, *, validation: dict | None = None) -> Path:
    """Write ``model`` to ``path`` (a ``.npz``; the suffix is added when missing) and a
    ``.json`` sidecar; atomic: a crash never leaves a half-written model under the real name."""
    import sklearn
    import torch

    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    arrays: dict = {}
    scalars: dict = {}
    _flatten(model._state(), "", arrays, scalars)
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
    header = json.dumps({**meta, "state_scalars": scalars}, default=str)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **{"__header__": np.frombuffer(header.encode(), dtype=np.uint8)},
                 **{f"state{_SEP}{k}": v for k, v in arrays.items()})
    tmp.replace(path)
    path.with_name(path.name + ".json").write_text(json.dumps(meta, indent=2, default=str))
    return path


def _read(path: Path) -> tuple[dict, dict]:
    head = path.read_bytes()[:2]
    if head[:1] == b"\x80":
        raise SurrogateError(
            f"surrogate file {str(path)!r} is a Python pickle; chicane does not load pickles "
            "(loading one runs whatever code it holds). Retrain the model from the campaign "
            "(`chicane campaign report DIR`)")
    if head != b"PK":
        raise SurrogateError(f"surrogate file {str(path)!r} is not a chicane surrogate "
                             f"(expected a {FORMAT} .npz file)")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data["__header__"]).decode())
            arrays = {k[len("state" + _SEP):]: np.array(data[k]) for k in data.files
                      if k.startswith("state" + _SEP)}
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, json.JSONDecodeError,
            UnicodeDecodeError, io.UnsupportedOperation) as exc:
        raise SurrogateError(
            f"surrogate file {str(path)!r} is not a readable chicane surrogate: {exc}") from None
    return header, arrays


def load(path, *, box: DesignBox | None = None):
    """Load a model saved by ``save``. With ``box``, refuse a model trained for another box."""
    path = Path(path)
    if not path.is_file():
        raise SurrogateError(f"surrogate file {str(path)!r} does not exist")
    meta, arrays = _read(path)
    if meta.get("format") != FORMAT:
        raise SurrogateError(
            f"surrogate file {str(path)!r} has format {meta.get('format')!r}, expected {FORMAT!r}")
    saved = DesignBox.from_dict(meta["box"])
    if box is not None and saved != box:
        raise SurrogateError(
            f"surrogate {str(path)!r} was trained for another design box: "
            + "; ".join(saved.differences(box)))
    kinds = registry()
    cls = kinds.get(meta.get("kind"))
    if cls is None:
        raise SurrogateError(f"surrogate file {str(path)!r} holds kind {meta.get('kind')!r}; "
                             f"known kinds are {sorted(kinds)}")
    if meta["kind"] == "feasibility-classifier":
        model = cls(saved, column=meta["feasible_column"], **meta["params"])
    else:
        model = cls(saved, target=meta["target"], gradients=meta["gradients"],
                    feasible_column=meta["feasible_column"], **meta["params"])
    model._set_state(_unflatten(arrays, meta.get("state_scalars", {})))
    model.metadata = dict(meta["training"])
    model.validation = dict(meta["validation"])
    model.versions = dict(meta["versions"])
    return model
