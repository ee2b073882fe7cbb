"""Campaign errors: one line naming the file, field, value and what was expected."""

from __future__ import annotations

import errno

from fullmodel.errors import ChicaneError

__all__ = ["CampaignError", "write_error"]


class CampaignError(ChicaneError, ValueError):
    """A campaign spec, folder or storage is not usable as given."""


def write_error(path, exc: OSError) -> CampaignError:
    """The one-line error of a write that failed (full disk, read-only, permission, quota)."""
    why = {errno.ENOSPC: "the disk is full", errno.EROFS: "the file system is read-only",
           errno.EACCES: "permission denied", errno.EDQUOT: "the disk quota is exceeded"}.get(
        exc.errno, exc.strerror or str(exc))
    return CampaignError(f"cannot write {str(path)!r}: {why} (errno {exc.errno}); nothing "
                         "stored before was changed")
