"""Checking stored solves against their checksums; a corrupted one is reported and re-solved.

Each completed trial records its artifact (``solves/trial-N.json``) and the JSON's sha256; the
JSON holds the sha256 of the trajectory and of the primal-dual vectors. :func:`verify_campaign`
checks the chain for every completed trial. A mismatch (a changed, truncated or missing file)
is reported, the trial is listed in the study attribute ``chicane:corrupt`` (so tables,
surrogates, reports, warm starts and the budget leave it out: it is not read as data) and its
design is queued again (``resolve_of``), so a fresh solve takes its place. The damaged files
are renamed ``*.corrupt`` in the folder, kept for inspection.
"""

from __future__ import annotations

import logging
from pathlib import Path

from optuna.trial import TrialState

from .folder import CORRUPT_ATTR, CampaignFolder, CorruptArtifact

__all__ = ["verify_campaign"]

log = logging.getLogger("chicane.integrity")


def verify_campaign(folder: CampaignFolder, study, *, requeue: bool = True) -> list[dict]:
    """Check every completed trial's stored solve; returns the newly found corrupt ones as
    ``{"trial", "artifact", "reason"}``."""
    corrupt = dict(study.user_attrs.get(CORRUPT_ATTR, {}))
    found = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        art = t.user_attrs.get("artifact")
        if not art or str(t.number) in corrupt:
            continue
        stem = folder.root / Path(art).with_suffix("")
        try:
            folder.verify_solve(stem, t.user_attrs.get("artifact_sha256"))
        except CorruptArtifact as exc:
            found.append({"trial": t.number, "artifact": art, "reason": str(exc)})
            corrupt[str(t.number)] = str(exc)
            for suffix in (".json", ".parquet", ".npz"):
                p = stem.with_suffix(suffix)
                if p.exists():
                    p.replace(p.with_name(p.name + ".corrupt"))
            log.warning("trial %d: %s; re-queued", t.number, exc)
            if requeue and t.system_attrs.get("chicane:proposal") != "refine":
                study.enqueue_trial(dict(t.params), user_attrs={"resolve_of": t.number},
                                    skip_if_exists=False)
    if found:
        study.set_user_attr(CORRUPT_ATTR, corrupt)
    return found
