"""chicane.campaigns: campaign files, folders, workers, reports, what-if, the command line.

Names load on first use (``lazy_loader.attach``, PEP 562): the command line's fast paths
(``chicane whatif``) do not pay for CasADi, Optuna or torch.
"""

from __future__ import annotations

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submodules=["whatif"],
    submod_attrs={
        "errors": ["CampaignError"],
        "spec": ["CampaignSpec", "load_spec", "preset_specs"],
        "folder": ["CampaignFolder"],
        "campaign": ["run_campaign", "campaign_status", "export_campaign", "train_surrogates"],
        "worker": ["run_worker"],
        "evaluator": ["LapTimeEvaluator"],
        "report": ["write_report"],
    },
)
