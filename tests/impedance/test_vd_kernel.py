"""Replay tests: the compiled variable-damping step (impedance/_vd_kernel.py) equals
VariableDamping.step bit for bit (the same float operations in the same order)."""

import functools
from pathlib import Path

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.impedance import make_estimator
from cocarry.impedance._vd_kernel import pack_vd, vd_reset, vd_step
from cocarry.impedance.variable_damping import VariableDamping

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "thesis_ch6.toml"


@functools.cache
def _thesis_ch6_inputs():
    """(tcp, force) of a closed-loop thesis_ch6 run: the estimator's inputs."""
    from cocarry.system.runner import run_scenario
    from cocarry.system.scenario import load_scenario

    log = run_scenario(load_scenario(SCENARIO), engine="python").log   # the reference loop
    return log["tcp"].copy(), log["force"].copy()


def _thesis_estimator():
    # the scenario's [estimator.settings]
    return make_estimator("variable-damping", 0.002, mass=3.0, b_c=0.0, p_max=0.02,
                          p_min=-0.02)


def _assert_same_state(e, st):
    vpar, sos, zi, vstate, zf = st
    state, x_prev, v_prev, _ = e._fast
    assert vstate[0] == 1.0
    assert np.array_equal(vstate[1:4], x_prev) and np.array_equal(vstate[4:7], v_prev)
    assert np.array_equal(zf, np.array(state))


def _replay(e, X, F, pack_at=0):
    """Drive ``e`` and its packed kernel with the same samples; assert equal outputs and state
    at every step. Returns the kernel's outputs (n, 4, 3)."""
    e.reset()
    for k in range(pack_at):
        e.step(X[k], F[k])
    st = pack_vd(e)
    outs = np.empty((len(X) - pack_at, 4, 3))
    for j, k in enumerate(range(pack_at, len(X))):
        ref = e.step(X[k], F[k])
        out = outs[j]
        assert vd_step(*st, X[k], F[k], out) == 0
        assert np.array_equal(out[0], ref.mass), k
        assert np.array_equal(out[1], ref.damping), k
        assert np.array_equal(out[2], ref.stiffness), k
        assert np.array_equal(out[3], e.intent), k
        _assert_same_state(e, st)
    return outs


def test_replay_of_a_thesis_ch6_run_is_bit_identical():
    X, F = _thesis_ch6_inputs()
    outs = _replay(_thesis_estimator(), X, F)
    d = outs[:, 1]
    # both branches of eq. 3.31 and of the stiffness (d < 0: k = 0) are exercised
    assert (outs[:, 3] > 0).any() and (outs[:, 3] < 0).any()
    assert (d < 0).any() and (d > 0).any()
    assert (outs[:, 2][d < 0] == 0).all() and (outs[:, 2][d > 0] > 0).all()


def _minjerk(n=1500, seed=2):
    from cocarry.trajectories import flash_hogan

    t = np.arange(n) * 0.002
    mo = flash_hogan([0.4, -0.1, 0.3], [0.7, -0.1, 0.1], 1.5, t=np.clip(t - 0.3, 0.0, 1.5))
    x = mo.position + np.random.default_rng(seed).normal(0.0, 1e-5, mo.position.shape)
    x[:, 1] = -0.1                      # an exactly still axis: intent 0, damping b_c
    f = 3.0 * mo.acceleration
    return x, f


@pytest.mark.parametrize("settings", [
    {},                                                         # class defaults
    {"b_c": 5.0, "s": 0.8, "mass": [1.0, 2.0, 4.0], "cutoff": 25.0},
    {"p_max": [0.02, 0.05, 1e-6], "p_min": [-1e-6, -0.03, -0.02], "b_ub": 100.0, "b_lb": -5.0},
])
def test_minimum_jerk_with_noise_and_a_still_axis(settings):
    X, F = _minjerk()
    outs = _replay(VariableDamping(0.002, **settings), X, F)
    e = VariableDamping(0.002, **settings)
    # the still axis (only the filter's rounding moves): no intent, the resting damping
    assert np.all(np.abs(outs[:, 3, 1]) < 1e-20)
    assert np.allclose(outs[:, 1, 1], e.b_c, rtol=0, atol=1e-9)


def test_extreme_gains_saturate_without_overflow():
    """|k p| of thousands: the logistic's exp(-u) / exp(u) branches must not overflow."""
    X, F = _minjerk(n=800)
    e = VariableDamping(0.002, p_max=1e-9, p_min=-1e-9)
    outs = _replay(e, X, F)
    assert np.isfinite(outs).all()
    assert (outs[:, 1, 0] == e.b_lb + e.b_c).any() and (outs[:, 1, 0] == e.b_ub + e.b_c).any()


def test_packing_a_running_estimator_continues_identically():
    X, F = _thesis_ch6_inputs()
    _replay(_thesis_estimator(), X[:1500], F[:1500], pack_at=900)


def test_non_finite_input_is_a_fault_and_changes_nothing():
    X, F = _minjerk(n=50)
    e = _thesis_estimator()
    e.reset()
    st = pack_vd(e)
    out = np.zeros((4, 3))
    for k in range(20):
        e.step(X[k], F[k])
        vd_step(*st, X[k], F[k], out)
    saved = [a.copy() for a in st]
    out_saved = out.copy()
    for x, f in ((np.array([0.1, np.nan, 0.2]), F[20]), (X[20], np.array([np.inf, 0, 0])),
                 (np.array([1e308, 1e308, 0.0]), F[20])):       # the sum overflows: a fault
        with pytest.raises(CocarryError):
            e.step(x, f)
        assert vd_step(*st, x, f, out) == 1
        assert all(np.array_equal(a, b) for a, b in zip(st, saved, strict=True))
        assert np.array_equal(out, out_saved)
    _assert_same_state(e, st)


def test_first_sample_starts_the_filter_at_rest():
    """sosfilt_zi initial state: a constant input gives zero velocity and intent at once."""
    e = _thesis_estimator()
    st = pack_vd(e)
    out = np.empty((4, 3))
    for _ in range(5):
        assert vd_step(*st, np.array([0.3, -0.2, 0.5]), np.zeros(3), out) == 0
        assert np.allclose(st[3][1:4], [0.3, -0.2, 0.5], rtol=1e-14, atol=0)
        assert np.all(np.abs(out[3]) < 1e-9)


def test_pack_rejects_other_estimators():
    class Tweaked(VariableDamping):
        pass

    with pytest.raises(CocarryError, match="VariableDamping"):
        pack_vd(Tweaked())
    with pytest.raises(CocarryError, match="VariableDamping"):
        pack_vd(make_estimator("online", 0.002))


def test_compiled_reset_equals_packing_a_reset_estimator():
    X, F = _thesis_ch6_inputs()
    e = _thesis_estimator()
    st = pack_vd(e)
    out = np.empty((4, 3))
    for k in range(500):
        vd_step(*st, X[k], F[k], out)
    vd_reset(st[3], st[4])
    e.reset()
    fresh = pack_vd(e)
    assert all(np.array_equal(a, b) for a, b in zip(st, fresh, strict=True))
    for k in range(500, 900):
        ref = e.step(X[k], F[k])
        vd_step(*st, X[k], F[k], out)
        assert np.array_equal(out[1], ref.damping) and np.array_equal(out[3], e.intent)


def test_warm_up_compiles_the_kernels():
    from cocarry.impedance import _vd_kernel

    _vd_kernel.warm_up()
    assert vd_step.signatures and vd_reset.signatures
