"""Campaign errors: one line naming the file, field, value and what was expected."""

from __future__ import annotations

from fullmodel.errors import ChicaneError

__all__ = ["CampaignError"]


class CampaignError(ChicaneError, ValueError):
    """A campaign spec, folder or storage is not usable as given."""
