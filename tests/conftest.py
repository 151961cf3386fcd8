"""Shared test fixtures.

Material from ``../shared`` (the thesis' data) is looked up beside the repository and tests that
need it are skipped with a clear reason when it is absent; the project's own tests never need it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("COCARRY_SHARED", REPO.parent / "shared"))
THESIS_DATA = SHARED / "data" / "thesis"


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared thesis material not found at {path} (set COCARRY_SHARED)")
    return path


@pytest.fixture
def shared_dir() -> Path:
    """``../shared`` beside the repo (skips when absent)."""
    return _need(SHARED)


@pytest.fixture
def mjt_reference_dir() -> Path:
    """The thesis' MATLAB minimum-jerk output (skips when absent)."""
    return _need(THESIS_DATA / "mjt_reference")


@pytest.fixture
def physical_recordings() -> list[Path]:
    """``physical_traj_1.csv`` and ``physical_traj_2.csv`` (skips when absent)."""
    paths = [THESIS_DATA / f"physical_traj_{k}.csv" for k in (1, 2)]
    for p in paths:
        _need(p)
    return paths
