"""The campaign folder: identity, study storage, solve artifacts (checksummed), surrogates.

Layout::

    DIR/campaign.json          name, spec fingerprint, storage URL, created, deadline
    DIR/spec.toml              the spec as it was when the campaign was created
    DIR/study.journal          default storage: Optuna's journal file (file-locked appends,
                               made for several processes; no "database is locked")
    DIR/solves/trial-000012.{json,parquet,npz}   every solve, written before it is reported
    DIR/surrogates/            trained models (pickle + numpy-only export for what-if)
    DIR/logs/, DIR/report/

Opening a folder never changes it unless the campaign in it is the one asked for.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import time
from pathlib import Path

import numpy as np

from .errors import CampaignError
from .spec import CampaignSpec, load_spec

__all__ = ["CampaignFolder", "open_storage"]

IDENTITY = "campaign.json"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def open_storage(url: str, folder: Path | None = None):
    """An Optuna storage for ``url``: empty -> journal file in ``folder``; ``journal:PATH``
    or a path ending in ``.journal`` -> journal file; anything else -> RDB (sqlite://,
    postgresql://, mysql://). An unreachable storage is a one-line :class:`CampaignError`."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    try:
        if not url:
            if folder is None:
                raise CampaignError("no storage URL and no campaign folder to put one in")
            return JournalStorage(JournalFileBackend(str(folder / "study.journal")))
        if url.startswith("journal:") or url.endswith(".journal"):
            path = Path(url.removeprefix("journal:").removeprefix("//"))
            if not path.parent.is_dir():
                raise CampaignError(f"storage {url!r}: folder {str(path.parent)!r} does not exist")
            return JournalStorage(JournalFileBackend(str(path)))
        return optuna.storages.RDBStorage(url, engine_kwargs={"pool_pre_ping": True})
    except CampaignError:
        raise
    except Exception as exc:  # noqa: BLE001 - any driver error: the storage is unreachable
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CampaignError(f"storage {url!r} cannot be reached: {first}") from None


class CampaignFolder:
    def __init__(self, root: Path, identity: dict):
        self.root = Path(root)
        self.identity = identity
        self.spec: CampaignSpec = load_spec(self.root / "spec.toml")

    # -- creation and identity -----------------------------------------------------------------
    @classmethod
    def create_or_open(cls, spec: CampaignSpec, root, storage_url: str | None = None
                       ) -> CampaignFolder:
        root = Path(root)
        ident = root / IDENTITY
        if ident.exists():
            folder = cls.open(root)
            have = folder.identity
            if have["name"] != spec.name:
                raise CampaignError(
                    f"folder {str(root)!r} belongs to campaign {have['name']!r}, not "
                    f"{spec.name!r}; choose another --dir")
            if have["fingerprint"] != spec.fingerprint():
                raise CampaignError(
                    f"folder {str(root)!r} holds campaign {spec.name!r} run with another "
                    "vehicle, track, design box or evaluator; choose another --dir or restore "
                    f"the spec in {str(root / 'spec.toml')!r}")
            return folder
        if root.exists() and any(root.iterdir()):
            raise CampaignError(f"folder {str(root)!r} exists, is not empty and holds no "
                                f"{IDENTITY}; choose another --dir")
        url = storage_url if storage_url is not None else spec.storage_url
        root.mkdir(parents=True, exist_ok=True)
        try:
            storage = open_storage(url, root)
            import optuna

            optuna.logging.set_verbosity(optuna.logging.WARNING)
            study = optuna.create_study(study_name=spec.name, storage=storage,
                                        direction="minimize", load_if_exists=True)
            if spec.sampler == "grid" and not study.get_trials(deepcopy=False):
                for point in spec.grid_points():  # the fixed grid, queued in order
                    study.enqueue_trial(point)
        except Exception:
            shutil.rmtree(root, ignore_errors=True)  # we created it: leave nothing behind
            raise
        for sub in ("solves", "surrogates", "logs", "report"):
            (root / sub).mkdir(exist_ok=True)
        shutil.copyfile(spec.path, root / "spec.toml")
        identity = {"name": spec.name, "fingerprint": spec.fingerprint(), "storage_url": url,
                    "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    "spec_source": spec.path}
        (root / IDENTITY).write_text(json.dumps(identity, indent=2))
        return cls(root, identity)

    @classmethod
    def open(cls, root) -> CampaignFolder:
        root = Path(root)
        ident = root / IDENTITY
        if not ident.is_file():
            raise CampaignError(f"{str(root)!r} is not a campaign folder (no {IDENTITY})")
        try:
            identity = json.loads(ident.read_text())
        except json.JSONDecodeError as exc:
            raise CampaignError(f"{ident}: not valid JSON ({exc})") from None
        return cls(root, identity)

    def storage(self, url: str | None = None):
        return open_storage(self.identity["storage_url"] if url is None else url, self.root)

    def set_deadline(self, hours: float | None) -> None:
        self.identity["deadline"] = None if hours is None else time.time() + 3600 * hours
        tmp = self.root / (IDENTITY + ".tmp")
        tmp.write_text(json.dumps(self.identity, indent=2))
        tmp.replace(self.root / IDENTITY)

    @property
    def deadline(self) -> float | None:
        return self.identity.get("deadline")

    # -- solve artifacts -----------------------------------------------------------------------
    def solve_stem(self, number: int, tag: str = "trial") -> Path:
        return self.root / "solves" / f"{tag}-{number:06d}"

    def save_solve(self, stem: Path, result, extra: dict | None = None) -> Path:
        """Write trajectory (Parquet), primal-dual vectors (npz) and a JSON with checksums.
        The JSON is written last, atomically: a solve exists once its JSON does."""
        pq, npz, js = stem.with_suffix(".parquet"), stem.with_suffix(".npz"), stem.with_suffix(
            ".json")
        result.trajectory.to_parquet(pq, index=False)
        raw = {k: np.asarray(v) for k, v in (result.raw or {}).items()}
        np.savez(npz, **raw)
        meta = result.to_dict()
        meta.update(extra or {})
        meta["checksums"] = {pq.name: _sha256(pq), npz.name: _sha256(npz)}
        meta["host"] = socket.gethostname()
        meta["pid"] = os.getpid()
        tmp = js.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(meta, indent=2, default=float))
        tmp.replace(js)
        return js

    def solve_index(self) -> list[dict]:
        """Metadata of every stored solve (JSON only; cheap)."""
        out = []
        for js in sorted((self.root / "solves").glob("*.json")):
            try:
                meta = json.loads(js.read_text())
            except (json.JSONDecodeError, OSError):
                continue
            meta["stem"] = str(js.with_suffix(""))
            out.append(meta)
        return out

    def load_solve(self, stem, *, verify: bool = True):
        """A stored solve as a ``LapTimeResult`` with its primal-dual vectors (for warm starts);
        checksums verified."""
        from fullmodel.laptime import LapTimeResult

        stem = Path(stem)
        meta = json.loads(stem.with_suffix(".json").read_text())
        if verify:
            for name, digest in meta.get("checksums", {}).items():
                if _sha256(stem.parent / name) != digest:
                    raise CampaignError(f"solve artifact {str(stem.parent / name)!r} does not "
                                        "match its checksum: it was changed or is truncated")
        result = LapTimeResult.load(stem)
        with np.load(stem.with_suffix(".npz")) as raw:
            result.raw.update({k: raw[k] for k in raw.files})
        return result
