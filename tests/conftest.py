"""Shared fixtures: the data files of ../shared (tests that need them skip when it is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
SHARED_TIRES = sorted((SHARED / "tires").glob("*.tir")) if (SHARED / "tires").is_dir() else []
PACKAGE_TIRES = sorted((REPO / "fullmodel" / "data" / "tires").glob("*.tir"))


def shared_tire(name: str) -> Path:
    path = SHARED / "tires" / name
    if not path.is_file():
        pytest.skip(f"{path} not available (../shared absent)")
    return path


@pytest.fixture(params=[p.name for p in SHARED_TIRES + PACKAGE_TIRES] or ["<none>"])
def tire_path(request) -> Path:
    """Every .tir file of ../shared/tires and of the package."""
    for p in SHARED_TIRES + PACKAGE_TIRES:
        if p.name == request.param:
            return p
    pytest.skip("no tire files available")
