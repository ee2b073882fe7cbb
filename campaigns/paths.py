"""Where chicane writes when the user names no place (imports nothing: the CLI stays fast)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["OUTPUT_ROOT"]

#: the one place outputs go when no --out/--dir is given, relative to the working directory;
#: outside the source tree and the installed package (ignored by git, removed by make clean)
OUTPUT_ROOT = Path("chicane-output")
