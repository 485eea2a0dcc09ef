"""Shared test fixtures: where the shared real data lives, and a skip marker when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_REAL = Path(
    os.environ.get("SKYFACTOR_SHARED_DATA", REPO.parent / "shared" / "data" / "real")
).resolve()


def real_data(*parts: str) -> Path:
    """Path of a file in the shared real-data folder; skips the calling test when it is absent."""
    p = SHARED_REAL.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared real data not available: {p} (set SKYFACTOR_SHARED_DATA to its folder)")
    return p
