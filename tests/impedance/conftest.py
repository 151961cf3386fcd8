"""Simulated-human data shared by the impedance tests (cached per session)."""

import functools

import numpy as np
import pytest

from cocarry.human import HumanArm, simulate_interaction, task_intention
from cocarry.impedance import Probe
from cocarry.trajectories import SensorNoise


@functools.cache
def _sim(M, D, K, noise, duration=6.0, band=(3.0, 10.0), amplitude=0.004, kind="multisine",
         stiffen=None, seed=0):
    from cocarry.human import ParameterChange

    intent = task_intention([0, 0, 0], [0.25, -0.15, 0.1], 1.0, 2.0, duration)
    changes = [ParameterChange(stiffen[0], stiffness=stiffen[1])] if stiffen else []
    arm = HumanArm(M, D, K, intention=intent, changes=changes,
                   noise=SensorNoise(drift_std=0.05, seed=seed) if noise else None)
    pr = Probe(band=band, amplitude=amplitude, kind=kind, start=1.0, seed=seed)
    return simulate_interaction(arm, duration, probe=pr, seed=seed)


@pytest.fixture
def sim():
    """``sim(M, D, K, noise, **kw)`` → recorded Trajectory of a simulated human with a probe."""
    return _sim


def _rel(est, truth):
    return float(np.max(np.abs(np.asarray(est, float) / truth - 1)))


@pytest.fixture
def rel():
    """Worst relative error over the axes."""
    return _rel
