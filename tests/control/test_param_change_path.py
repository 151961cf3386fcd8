"""Regression: parameters changing every cycle (the online-estimator use) give the same
trajectory as the implementation before the plain-float parameter path was added.

``data/param_change_reference.npz`` was recorded with the code at commit 7636268 (numpy
parameter path) by ``PYTHONPATH=src python tests/control/test_param_change_path.py --record``;
the test replays the same schedules and compares p_c, q_c and the tank level to <= 1e-12.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

from cocarry.control import AdmittanceController, EnergyTank, RateLimiter
from cocarry.control.safety import SafetyLimits
from cocarry.errors import CocarryError

REF = pathlib.Path(__file__).parent / "data" / "param_change_reference.npz"
N = 3000
KINDS = ("scalar", "diagonal", "full", "mixed")


def _sym(rng_a, base, i, scale):
    """A symmetric, off-diagonal matrix varying with step i (deterministic)."""
    a = np.array([[0.0, 0.3, -0.2], [0.3, 0.0, 0.25], [-0.2, 0.25, 0.0]]) * scale
    return np.diag(base) + np.sin(rng_a * i) * a


def _params(kind: str, i: int):
    t = i * 0.002
    s = np.sin(3.0 * t)
    if kind == "scalar" or (kind == "mixed" and i % 3 == 0):
        # damping dips negative (the tank must act), jumps beyond the rate limits
        return dict(damping=13.4 + 40.0 * s, rot_damping=6.5 + 8.0 * np.sin(2.0 * t),
                    stiffness=15.0 + 10.0 * np.cos(t), mass=3.0 + 0.5 * s)
    if kind == "diagonal" or (kind == "mixed" and i % 3 == 1):
        return dict(damping=np.array([13.4 + 40.0 * s, 20.0 - 5.0 * s, 8.0 + 30.0 * s]),
                    stiffness=np.array([15.0, 15.0 + 10.0 * s, 30.0]),
                    mass=np.array([3.0, 3.0 + 0.5 * s, 2.5]),
                    rot_damping=np.array([6.5, 6.5 + 9.0 * np.sin(2.0 * t), 4.0]),
                    rot_stiffness=np.array([7.0, 7.0 + 3.0 * s, 5.0 + 4.5 * s]),
                    rot_mass=np.array([1.5, 1.5, 1.5 + 0.2 * s]))
    return dict(damping=_sym(0.7, [13.4 + 30.0 * s, 20.0, 12.0], i, 8.0),
                stiffness=_sym(1.1, [15.0, 18.0 + 5 * s, 30.0], i, 5.0),
                mass=_sym(0.3, [3.0, 3.2, 2.8], i, 0.5),
                rot_damping=_sym(0.9, [6.5, 6.5 + 5.0 * s, 5.0], i, 2.0),
                rot_stiffness=_sym(0.5, [7.0, 9.0, 8.0 + 4 * s], i, 2.0),
                rot_mass=_sym(0.2, [1.5, 1.4, 1.6], i, 0.2))


def run(kind: str) -> np.ndarray:
    """(N, 8) array: p_c, q_c, tank level after each step of one schedule."""
    adm = AdmittanceController(mass=3.0, damping=13.4, stiffness=15.0, rot_mass=1.5,
                               rot_damping=6.5, rot_stiffness=7.0, dt=0.002,
                               tank=EnergyTank(initial=0.3), rate_limiter=RateLimiter(),
                               limits=SafetyLimits() if kind != "scalar" else None)
    p_d = np.array([0.6, 0.1, 0.5])
    q_d = np.array([1.0, 0.0, 0.0, 0.0])
    adm.reset(p_d, q_d)
    out = np.empty((N, 8))
    for i in range(N):
        t = i * 0.002
        f = np.array([15 * np.sin(1.3 * t), 10 * np.sin(0.9 * t + 1), 8 * np.cos(2.1 * t)])
        tq = np.array([1.5 * np.sin(1.7 * t), -1.0 * np.cos(1.1 * t), 2.0 * np.sin(0.6 * t)])
        adm.set_parameters(**_params(kind, i))
        p, q = adm.step(f, tq, p_d + 0.05 * np.sin(t), q_d)
        out[i, :3], out[i, 3:7], out[i, 7] = p, q, adm.tank_level
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_parameter_changes_every_cycle_match_reference(kind):
    ref = np.load(REF)[kind]
    got = run(kind)[::10]
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


if __name__ == "__main__" and "--record" in sys.argv:
    np.savez_compressed(REF, **{k: run(k)[::10] for k in KINDS})   # every 10th step
    for k in KINDS:
        print(k, np.load(REF)[k][-1])


@pytest.mark.parametrize("name,value", [("mass", 0.0), ("mass", -1.0), ("rot_mass", 0.0),
                                        ("stiffness", -1e-9), ("rot_stiffness", -2.0),
                                        ("damping", float("nan")), ("rot_damping", np.inf),
                                        ("mass", np.float64("nan"))])
def test_scalar_fast_path_keeps_validation(name, value):
    adm = AdmittanceController(3.0, 13.4, 15.0, 1.5, 6.5, 7.0)
    with pytest.raises(CocarryError, match=name):
        adm.set_parameters(**{name: value})


def test_scalar_fast_path_values():
    adm = AdmittanceController(3.0, 13.4, 15.0, 1.5, 6.5, 7.0)
    adm.damping = -20.0                                    # indefinite damping is allowed
    adm.stiffness = 0.0
    adm.rot_damping = np.float64(0.0)
    assert np.array_equal(adm.damping, -20.0 * np.eye(3))
    assert np.array_equal(adm.stiffness, np.zeros((3, 3)))
    assert np.array_equal(adm.rot_damping, np.zeros((3, 3)))
