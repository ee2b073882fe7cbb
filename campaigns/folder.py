"""The campaign folder: identity, study storage, solve artifacts (checksummed), surrogates.

Layout::

    DIR/campaign.json          name, spec fingerprint, storage URL, spec base folder, created
    DIR/spec.toml              the spec as it was when the campaign was created
    DIR/study.journal          default storage: Optuna's journal file (file-locked appends,
                               made for several processes; no "database is locked")
    DIR/solves/trial-000012.{json,parquet,npz}   every solve, written before it is reported
                               (with an RDB storage: a checked local cache of the database's
                               ``chicane_artifact`` rows; see artifacts.py)
    DIR/surrogates/            trained models (.npz + JSON, never pickle; numpy-only export)
    DIR/logs/, DIR/report/

The study itself carries what every worker on every machine must agree on, as study user
attributes: the spec text (``chicane:spec``), its fingerprint, the budget (``chicane:solves``,
``chicane:deadline``) and the trials whose stored result failed its checksum
(``chicane:corrupt``). A worker on another machine can therefore join with nothing but the
storage URL and the study name (:meth:`CampaignFolder.join`).

Opening a folder never changes it unless the campaign in it is the one asked for.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import socket
import time
from pathlib import Path

import numpy as np

from .artifacts import DatabaseArtifacts, FolderArtifacts, sha256_bytes
from .errors import CampaignError, write_error
from .spec import CampaignSpec, load_spec
from .storage import engine_of, is_rdb, open_storage, redact

__all__ = ["CampaignFolder", "open_storage", "CorruptArtifact", "SPEC_ATTR", "CORRUPT_ATTR",
           "corrupt_trials", "was_redone"]

IDENTITY = "campaign.json"
SPEC_ATTR, BASE_ATTR, FP_ATTR = "chicane:spec", "chicane:spec_base", "chicane:fingerprint"
SOLVES_ATTR, DEADLINE_ATTR, CORRUPT_ATTR = "chicane:solves", "chicane:deadline", "chicane:corrupt"


def corrupt_trials(attrs: dict) -> dict:
    """``{trial number (str): reason}`` of the trials whose stored result failed its checksum
    (``attrs``: the study's user attributes); they are solved again and never read as data."""
    return attrs.get(CORRUPT_ATTR, {})


def was_redone(trial) -> bool:
    """A FAIL trial whose design was queued again (its worker died, or its result could not be
    stored), or that was never solved (its ask's reply was lost, ``unsolved``): it counts
    neither as a failure nor against the budget."""
    return bool(trial.user_attrs.get("unsolved")) or bool(
        trial.user_attrs.get("requeued", trial.user_attrs.get("reaped")))


class CorruptArtifact(CampaignError):  # noqa: N818 - reads as the condition it names
    """A stored solve does not match its checksum (changed, truncated or missing)."""


class CampaignFolder:
    def __init__(self, root: Path, identity: dict, *, retry=None, defer_uploads: bool = False):
        """``retry``: ``(fn, what) -> fn()`` through outages (default :func:`storage.retrying`
        within the spec's ``outage_s``; a worker passes its own, which also tells its
        supervisor it is waiting, not hung); ``defer_uploads``: a database store's uploads
        are left to the caller (:meth:`take_uploads`) instead of made in :meth:`save_solve`."""
        self.root = Path(root)
        self.identity = identity
        self._retry = retry
        base = identity.get("spec_base") or (
            str(Path(identity["spec_source"]).parent) if identity.get("spec_source") else None)
        if base is not None and not Path(base).is_dir():
            base = None  # another machine: built-in vehicles and tracks still resolve
        self.spec: CampaignSpec = load_spec(self.root / "spec.toml", base=base)
        self._store = None
        self._storage = None
        self.defer_uploads = bool(defer_uploads)
        self._uploads: list = []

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
        spec_text = Path(spec.path).read_text()
        base = str(Path(spec.path).parent)
        made_root = not root.exists()
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(root, exc) from None
        try:
            storage = open_storage(url, root, create=True)
            import optuna

            optuna.logging.set_verbosity(optuna.logging.WARNING)
            try:  # the study may exist already: another machine created this campaign
                study = optuna.load_study(study_name=spec.name, storage=storage)
                fp = study.user_attrs.get(FP_ATTR)
                if fp is not None and fp != spec.fingerprint():
                    raise CampaignError(
                        f"storage {redact(url)!r} holds a campaign {spec.name!r} with another "
                        "vehicle, track, design box or evaluator; rename the campaign")
            except KeyError:
                study = optuna.create_study(study_name=spec.name, storage=storage,
                                            direction="minimize", load_if_exists=True)
                if spec.sampler == "grid" and not study.get_trials(deepcopy=False):
                    for point in spec.grid_points():  # the fixed grid, queued in order
                        study.enqueue_trial(point)
            attrs = study.user_attrs
            for key, value in ((SPEC_ATTR, spec_text), (BASE_ATTR, base),
                               (FP_ATTR, spec.fingerprint()), (SOLVES_ATTR, spec.solves)):
                if key not in attrs:
                    study.set_user_attr(key, value)
            for sub in ("solves", "surrogates", "logs", "report"):
                (root / sub).mkdir(exist_ok=True)
            (root / "spec.toml").write_text(spec_text)
            identity = {"name": spec.name, "fingerprint": spec.fingerprint(), "storage_url": url,
                        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                        "spec_source": spec.path, "spec_base": base}
            (root / IDENTITY).write_text(json.dumps(identity, indent=2))
        except BaseException as exc:
            if made_root:  # we created it: leave nothing behind
                shutil.rmtree(root, ignore_errors=True)
            else:  # it was empty: empty it again
                for p in root.iterdir() if root.is_dir() else ():
                    shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(
                        missing_ok=True)
            if isinstance(exc, OSError):
                raise write_error(root, exc) from None
            raise
        folder = cls(root, identity)
        folder._storage = storage
        return folder

    @classmethod
    def join(cls, storage_url: str, study_name: str, root) -> CampaignFolder:
        """A local folder for a worker on another machine: the spec comes from the study."""
        import optuna

        root = Path(root)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        storage = open_storage(storage_url, root)
        try:
            study = optuna.load_study(study_name=study_name, storage=storage)
        except KeyError:
            names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
            raise CampaignError(f"storage {redact(storage_url)!r} has no campaign named "
                                f"{study_name!r}; it has {names}") from None
        attrs = study.user_attrs
        if SPEC_ATTR not in attrs:
            raise CampaignError(f"study {study_name!r} in {redact(storage_url)!r} was not "
                                "created by chicane (no spec stored); create it with "
                                "`chicane campaign create SPEC --storage URL`")
        if (root / IDENTITY).exists():
            folder = cls.open(root)
            if (folder.identity["name"], folder.identity["fingerprint"]) != (
                    study_name, attrs[FP_ATTR]):
                raise CampaignError(f"folder {str(root)!r} holds campaign "
                                    f"{folder.identity['name']!r}, not the one in the storage; "
                                    "choose another --dir")
            folder._storage = storage
            return folder
        if root.exists() and any(root.iterdir()):
            raise CampaignError(f"folder {str(root)!r} exists, is not empty and holds no "
                                f"{IDENTITY}; choose another --dir")
        try:
            for sub in ("solves", "surrogates", "logs", "report"):
                (root / sub).mkdir(parents=True, exist_ok=True)
            (root / "spec.toml").write_text(attrs[SPEC_ATTR])
            identity = {"name": study_name, "fingerprint": attrs[FP_ATTR],
                        "storage_url": storage_url, "spec_base": attrs.get(BASE_ATTR),
                        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "joined": True}
            (root / IDENTITY).write_text(json.dumps(identity, indent=2))
        except OSError as exc:
            raise write_error(root, exc) from None
        folder = cls(root, identity)
        if folder.spec.fingerprint() != attrs[FP_ATTR]:
            raise CampaignError(f"the spec of campaign {study_name!r} gives another fingerprint "
                                "on this machine (another chicane version or vehicle/track "
                                "files that differ); workers must agree")
        folder._storage = storage
        return folder

    @classmethod
    def open(cls, root, *, storage_url: str | None = None, retry=None,
             defer_uploads: bool = False) -> CampaignFolder:
        """The campaign folder at ``root`` (its storage: ``storage_url`` when given, else the
        one it was created with); ``retry`` and ``defer_uploads`` as for the constructor."""
        root = Path(root)
        ident = root / IDENTITY
        if not ident.is_file():
            raise CampaignError(f"{str(root)!r} is not a campaign folder (no {IDENTITY})")
        try:
            identity = json.loads(ident.read_text())
        except json.JSONDecodeError as exc:
            raise CampaignError(f"{ident}: not valid JSON ({exc})") from None
        if storage_url:
            identity = dict(identity, storage_url=storage_url)
        return cls(root, identity, retry=retry, defer_uploads=defer_uploads)

    # -- storage -------------------------------------------------------------------------------
    @property
    def storage_url(self) -> str:
        return self.identity["storage_url"]

    def storage(self, url: str | None = None):
        if url is None or url == self.storage_url:
            if self._storage is None:
                self._storage = open_storage(self.storage_url, self.root)
            return self._storage
        self.identity = dict(self.identity, storage_url=url)
        self._store = None
        self._storage = open_storage(url, self.root)
        return self._storage

    def retry(self, fn, what: str):
        """``fn()`` through storage outages and a full disk: the ``retry`` given to the
        constructor, else for up to the spec's ``outage_s``."""
        if self._retry is not None:
            return self._retry(fn, what)
        from .storage import retrying

        return retrying(fn, what=what, url=self.storage_url, budget_s=self.spec.outage_s)

    @property
    def store(self):
        """Where this campaign's solve artifacts live (folder or database)."""
        if self._store is None:
            if is_rdb(self.storage_url):
                self._store = DatabaseArtifacts(engine_of(self.storage()), self.spec.name,
                                                self.root / "solves")
            else:
                self._store = FolderArtifacts(self.root / "solves")
        return self._store

    def check_writable(self) -> None:
        """A worker writes solves and logs here: fail at start, not after the first solve."""
        for sub in ("solves", "logs"):
            probe = self.root / sub / f".probe-{socket.gethostname()}-{os.getpid()}"
            try:
                (self.root / sub).mkdir(exist_ok=True)
                probe.write_bytes(b"x")
                probe.unlink()
            except OSError as exc:
                raise write_error(self.root / sub, exc) from None

    # -- campaign settings shared through the study ---------------------------------------------
    def set_budget(self, study, *, solves: int | None = None, hours: float | None = None
                   ) -> None:
        if solves is not None:
            study.set_user_attr(SOLVES_ATTR, int(solves))
            self.identity["solves"] = int(solves)
        deadline = None if hours is None else time.time() + 3600 * hours
        study.set_user_attr(DEADLINE_ATTR, deadline)
        self.identity["deadline"] = deadline
        tmp = self.root / (IDENTITY + ".tmp")
        try:
            tmp.write_text(json.dumps(self.identity, indent=2))
            tmp.replace(self.root / IDENTITY)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise write_error(self.root / IDENTITY, exc) from None

    def solves_budget(self, attrs: dict) -> int | None:
        return attrs.get(SOLVES_ATTR, self.identity.get("solves", self.spec.solves))

    @staticmethod
    def deadline_of(attrs: dict) -> float | None:
        return attrs.get(DEADLINE_ATTR)

    # -- solve artifacts -----------------------------------------------------------------------
    def solve_stem(self, number: int, tag: str = "trial") -> Path:
        return self.root / "solves" / f"{tag}-{number:06d}"

    def save_solve(self, stem: Path, result, extra: dict | None = None) -> Path:
        """Store trajectory (Parquet), primal-dual vectors (npz) and a JSON with checksums,
        the JSON last; returns the JSON's local path. ``self.last_sha256`` is the JSON's own
        checksum, which the reporting trial records. A full disk is waited out for up to the
        campaign's ``outage_s`` (:meth:`retry`); a read-only folder, or a disk still full then,
        is a one-line :class:`CampaignError`; neither leaves partial files."""
        stem = Path(stem)
        buf = io.BytesIO()
        result.trajectory.to_parquet(buf, index=False)
        pq = buf.getvalue()
        buf = io.BytesIO()
        np.savez(buf, **{k: np.asarray(v) for k, v in (result.raw or {}).items()})
        npz = buf.getvalue()
        names = [stem.name + ".parquet", stem.name + ".npz", stem.name + ".json"]
        meta = result.to_dict()
        meta.update(extra or {})
        meta["checksums"] = {names[0]: sha256_bytes(pq), names[1]: sha256_bytes(npz)}
        meta["host"] = socket.gethostname()
        meta["pid"] = os.getpid()
        js = json.dumps(meta, indent=2, default=float).encode()
        items = list(zip(names, (pq, npz, js), strict=True))
        local = FolderArtifacts(stem.parent, fsync=self.store.kind == "folder")
        def write():
            try:
                local.put_many(items)  # the local copy (the store itself, or its cache)
            except OSError as exc:
                raise write_error(stem.parent / names[0], exc) from None

        self.retry(write, f"writing solve {stem.name}")  # a full disk: wait for space
        if self.store.kind == "database":
            if self.defer_uploads:  # the caller uploads them (take_uploads) before reporting
                self._uploads.append((stem.name, items))
            else:
                self.retry(lambda: self.store.put_many(items), f"storing solve {stem.name}")
        self.last_sha256 = sha256_bytes(js)
        return stem.parent / names[2]

    def take_uploads(self) -> list:
        """The database uploads deferred since the last call: [(name, items)]."""
        out, self._uploads = self._uploads, []
        return out

    def solve_index(self) -> list[dict]:
        """Metadata of every stored solve (JSON only; cheap)."""
        out = []
        items = self.store.json_items()
        if self.store.kind == "database":  # this worker's solves whose upload is still due
            have = {name for name, _ in items}
            items += [(n, d) for n, d in FolderArtifacts(self.root / "solves").json_items()
                      if n not in have]
        for name, data in items:
            try:
                meta = json.loads(data)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            meta["stem"] = str(self.root / "solves" / name.removesuffix(".json"))
            out.append(meta)
        return out

    def _fetch(self, name: str, digest: str | None) -> bytes:
        """Bytes of artifact ``name``: the local copy if it matches ``digest``, else the
        store's (refreshing the local cache)."""
        local = self.root / "solves" / name
        if local.is_file():
            data = local.read_bytes()
            if digest is None or sha256_bytes(data) == digest or self.store.kind == "folder":
                return data
        if self.store.kind == "folder":
            raise CorruptArtifact(f"solve artifact {str(local)!r} is missing")
        data = self.store.get(name)
        if data is None:
            raise CorruptArtifact(f"solve artifact {name!r} is missing from the database")
        try:
            FolderArtifacts(local.parent).put_many([(name, data)])
        except OSError:
            pass  # a cache only
        return data

    def verify_solve(self, stem, json_sha256: str | None = None) -> dict:
        """The metadata of a stored solve after checking every checksum (the JSON's own
        against ``json_sha256`` when the trial recorded it); :class:`CorruptArtifact` if any
        part is changed, truncated or missing."""
        stem = Path(stem)
        name = stem.name + ".json"
        raw = self._fetch(name, json_sha256)
        if json_sha256 is not None and sha256_bytes(raw) != json_sha256:
            raise CorruptArtifact(f"solve artifact {str(stem) + '.json'!r} does not match the "
                                  "checksum its trial recorded: it was changed or is truncated")
        try:
            meta = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise CorruptArtifact(f"solve artifact {str(stem) + '.json'!r} is not valid JSON "
                                  f"({exc})") from None
        for part, digest in meta.get("checksums", {}).items():
            data = self._fetch(part, digest)
            if sha256_bytes(data) != digest:
                raise CorruptArtifact(f"solve artifact {str(stem.parent / part)!r} does not "
                                      "match its checksum: it was changed or is truncated")
        return meta

    def load_solve(self, stem, *, verify: bool = True, json_sha256: str | None = None):
        """A stored solve as a ``LapTimeResult`` with its primal-dual vectors (for warm starts);
        checksums verified (:class:`CorruptArtifact` otherwise)."""
        from fullmodel.laptime import LapTimeResult

        stem = Path(stem)
        if verify:
            self.verify_solve(stem, json_sha256)
        else:
            for suffix in (".json", ".parquet", ".npz"):
                self._fetch(stem.name + suffix, None)
        try:
            result = LapTimeResult.load(stem)
            with np.load(stem.with_suffix(".npz")) as raw:
                result.raw.update({k: raw[k] for k in raw.files})
        except Exception as exc:  # noqa: BLE001 - unreadable despite checksums: corrupt
            raise CorruptArtifact(f"solve artifact {str(stem)!r} cannot be read: "
                                  f"{type(exc).__name__}: {exc}") from None
        return result


def load_study(folder: CampaignFolder, storage_url: str | None = None):
    """The Optuna study of a campaign folder (its storage, or ``storage_url``)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = folder.storage(storage_url)
    try:
        return optuna.load_study(study_name=folder.spec.name, storage=storage)
    except KeyError:
        raise CampaignError(f"storage of {str(folder.root)!r} has no study named "
                            f"{folder.spec.name!r}") from None
