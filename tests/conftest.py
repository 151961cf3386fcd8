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


@pytest.fixture
def other_openblas_coretype() -> str:
    """An ``OPENBLAS_CORETYPE`` this CPU can run that is (usually) not the kernel OpenBLAS picks
    by itself, for tests that check results do not depend on the BLAS kernel's rounding:
    ``Zen`` (AVX2) where the CPU has AVX2, else ``Nehalem`` (SSE4.2). Forcing an AVX2 kernel on
    a CPU without it would crash the subprocess."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        flags = ""
    return "Zen" if " avx2" in flags else "Nehalem"


_LOOP_DIRS = ("system", "rtde", "control", "robot")


def pytest_collection_finish(session):
    """When the selected tests run the 500 Hz loop and numba's cache is cold (a fresh clone, CI),
    compile it now in two processes at once (:func:`cocarry.system.runner.prepare`): about 25 s
    less than the first such test compiling it alone. Warm, this costs a cache load (~0.3 s)."""
    if not any(any(f"tests/{d}/" in item.nodeid for d in _LOOP_DIRS) for item in session.items):
        return
    from cocarry.system import builtin_scenario
    from cocarry.system.runner import prepare

    prepare(builtin_scenario("thesis-ch6"))
