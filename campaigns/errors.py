"""Campaign errors: one line naming the file, field, value and what was expected."""

from __future__ import annotations

import errno

from fullmodel.errors import ChicaneError

__all__ = ["CampaignError", "DiskFull", "write_error"]

FULL = (errno.ENOSPC, errno.EDQUOT)


class CampaignError(ChicaneError, ValueError):
    """A campaign spec, folder or storage is not usable as given."""


class DiskFull(CampaignError):  # noqa: N818 - reads as the condition it names
    """A write failed for want of space (full disk or quota): transient, so a worker waits for
    space like it waits for a storage outage (``campaigns.storage.retrying``)."""


def write_error(path, exc: OSError) -> CampaignError:
    """The one-line error of a write that failed (full disk, read-only, permission, quota)."""
    why = {errno.ENOSPC: "the disk is full", errno.EROFS: "the file system is read-only",
           errno.EACCES: "permission denied", errno.EDQUOT: "the disk quota is exceeded"}.get(
        exc.errno, exc.strerror or str(exc))
    cls = DiskFull if exc.errno in FULL else CampaignError
    return cls(f"cannot write {str(path)!r}: {why} (errno {exc.errno}); nothing stored before "
               "was changed")
