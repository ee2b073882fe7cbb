"""chicane.campaigns: campaign files, folders, workers, reports, what-if, the command line.

Names load on first use (PEP 562): the command line's fast paths (``chicane whatif``) do not
pay for CasADi, Optuna or torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "CampaignError": "campaigns.errors",
    "CampaignSpec": "campaigns.spec",
    "load_spec": "campaigns.spec",
    "preset_specs": "campaigns.spec",
    "CampaignFolder": "campaigns.folder",
    "run_campaign": "campaigns.campaign",
    "campaign_status": "campaigns.campaign",
    "export_campaign": "campaigns.campaign",
    "train_surrogates": "campaigns.campaign",
    "run_worker": "campaigns.worker",
    "LapTimeEvaluator": "campaigns.evaluator",
    "write_report": "campaigns.report",
    "whatif": "campaigns.whatif",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'campaigns' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
