"""Replay tests: the compiled arx-thesis step (intention/_arx_kernel.py) equals WindowedARX.

The Python class is the reference. Both are driven with the same (x, f) sequences and every
prediction, model and forecast map must be the same bits at every step: the kernel runs the
same float operations in the same order and the same LAPACK dgelsy (through the same compiled
``_gelsy_fit``), so nothing but bit equality is accepted.
"""

import functools
from pathlib import Path

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.intention import ARXSpec, make_predictor
from cocarry.intention import arx as arx_mod
from cocarry.intention._arx_kernel import (
    EV_ACCEPTED,
    EV_FAILED,
    EV_UNSTABLE,
    _roots_within,
    arx_refit,
    arx_reset,
    arx_step,
    pack_arx,
)
from cocarry.intention.arx import WindowedARX, roots_within

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "thesis_ch6.toml"


@functools.cache
def _thesis_ch6_inputs():
    """(tcp, force, x_hat) of a closed-loop thesis_ch6 run (the predictor's inputs/outputs)."""
    from cocarry.system.runner import run_scenario
    from cocarry.system.scenario import load_scenario

    log = run_scenario(load_scenario(SCENARIO), engine="python").log   # the reference loop
    return log["tcp"].copy(), log["force"].copy(), log["x_hat"].copy()


def _assert_same_state(p, st, k):
    ipar, fpar, lwork, istate, ybuf, ubuf, model, gain = st
    assert istate[0] == p._i and istate[1] == p._n, k
    assert np.array_equal(ybuf, p._ybuf) and np.array_equal(ubuf, p._ubuf), k
    assert bool(istate[2]) == (p._models is not None), k
    if p._models is not None:
        na = p.spec.na
        for c, mdl in enumerate(p._models):
            assert np.array_equal(model[c, :na], mdl.a, equal_nan=True), k
            assert np.array_equal(model[c, na:], mdl.b, equal_nan=True), k
        pp, q, GY, GU, GF = p._gain
        assert (pp, q) == (ipar[8], ipar[9])
        assert np.array_equal(gain[:, :pp], GY.T, equal_nan=True), k
        assert np.array_equal(gain[:, pp:pp + q], GU.T, equal_nan=True), k
        assert np.array_equal(gain[:, pp + q], GF, equal_nan=True), k


def _replay(p, X, F, check_state=True, pack_at=0):
    """Drive ``p`` and its packed kernel; assert equal outputs (and state) every step. Returns
    the counts of the refit events and the number of forecast fallbacks (x_hat = x)."""
    p.reset(X[0])
    for k in range(pack_at):
        p.step(X[k], F[k])
    st = pack_arx(p)
    xh = np.empty(3)
    events = np.zeros(4, int)
    fallback = 0
    for k in range(pack_at, len(X)):
        ref = p.step(X[k], F[k])
        assert arx_step(*st, X[k], F[k], xh) == 0
        assert np.array_equal(xh, ref), (k, xh, ref)
        events[st[3][3]] += 1
        if p._models is not None and np.array_equal(ref, X[k]):
            fallback += 1
        if check_state:
            _assert_same_state(p, st, k)
    _assert_same_state(p, st, len(X))
    return events, fallback


@pytest.mark.parametrize("stagger", [True, False])
@pytest.mark.parametrize("stable_only", [False, True])
def test_replay_of_a_thesis_ch6_run_is_bit_identical(stagger, stable_only):
    X, F, x_hat = _thesis_ch6_inputs()
    p = make_predictor("arx-thesis", 50, 0.002, stagger=stagger, stable_only=stable_only)
    if stagger and not stable_only:     # the scenario's own configuration: the recorded
        ref = p.predict_batch(X, F)     # inputs are exactly what its predictor saw
        assert np.array_equal(ref, x_hat)
    events, _ = _replay(p, X, F)
    # the schedule: the first fit (all axes) at sample 22, then one axis per sample at phases
    # 0, 1, 2 of every 20 (stagger) or all axes every 20th sample
    n = np.arange(23, len(X) + 1)
    scheduled = 1 + int(np.sum(n % 20 < 3) if stagger else np.sum(n % 20 == 0))
    if stable_only:
        assert events[EV_UNSTABLE] > 50     # the guard rejects fits of this run
        assert events[EV_ACCEPTED] + events[EV_UNSTABLE] >= scheduled
    else:
        assert events[EV_ACCEPTED] == scheduled and events[EV_UNSTABLE] == 0
    assert events[EV_FAILED] == 0


def _minjerk(n=1500, still_axis=True, seed=3):
    from cocarry.trajectories import SensorNoise, flash_hogan

    dt = 0.002
    t = np.arange(n) * dt
    mo = flash_hogan([0.4, -0.1, 0.3], [0.7, -0.1 if still_axis else 0.1, 0.2], 2.0,
                     t=np.clip(t - 0.2, 0.0, 2.0))
    rng = np.random.default_rng(seed)
    x = mo.position + rng.normal(0.0, 2e-5, mo.position.shape)
    if still_axis:
        x[:, 1] = -0.1                  # exactly still: a constant regression column
    f = 3.0 * mo.acceleration + SensorNoise(seed=seed).sample(n, dt)
    if still_axis:
        f[:, 1] = 0.0                   # and no force: a zero column (rank-deficient fit)
    return x, f


@pytest.mark.parametrize("stagger", [True, False])
def test_minimum_jerk_with_noise_and_a_still_axis(stagger):
    X, F = _minjerk()
    for stable_only in (False, True):
        p = make_predictor("arx-thesis", 50, 0.002, stagger=stagger, stable_only=stable_only)
        events, _ = _replay(p, X, F, check_state=False)
        assert events[EV_ACCEPTED] > 0


def test_all_axes_at_rest():
    X = np.tile([0.5, 0.0, 0.25], (300, 1))
    F = np.zeros((300, 3))
    p = make_predictor("arx-thesis", 50, 0.002, stagger=True)
    events, fallback = _replay(p, X, F)
    assert events[EV_ACCEPTED] > 0


def test_unstable_fits_rejected_by_the_guard_and_forecast_fallback():
    """An axis growing 3 % per sample: A(q) has a root 1.03 > 2^(1/50). With stable_only every
    refit involving it is rejected (first the initial fit: no model at all; later only the
    staggered fits of that axis); without the guard the 50-step forecast leaves the 10 m
    plausibility bound and the prediction falls back to x."""
    rng = np.random.default_rng(5)
    n = 400
    k = np.arange(n)
    X = np.column_stack([0.01 * 1.03 ** k, 0.02 * np.sin(0.05 * k), 0.01 * np.cos(0.03 * k)])
    F = rng.normal(size=(n, 3))
    ev, fb = _replay(make_predictor("arx-thesis", 50, 0.002, stable_only=True, stagger=True),
                     X, F)
    assert ev[EV_ACCEPTED] == 0 and ev[EV_UNSTABLE] == n - 21
    ev, fb = _replay(make_predictor("arx-thesis", 50, 0.002, stable_only=False, stagger=True),
                     X, F)
    assert ev[EV_UNSTABLE] == 0 and fb > 50
    # stable first (a model exists), then axis 0 starts to grow: its staggered refits are
    # rejected, those of axes 1 and 2 accepted
    X2 = X.copy()
    X2[:, 0] = 0.01 * np.sin(0.04 * k) + np.where(k > 200, 1e-3 * (1.03 ** (k - 200) - 1), 0)
    p = make_predictor("arx-thesis", 50, 0.002, stable_only=True, stagger=True)
    ev, _ = _replay(p, X2, F)
    assert ev[EV_ACCEPTED] > 0 and ev[EV_UNSTABLE] > 0


def test_overflowing_forecast_falls_back_to_x():
    rng = np.random.default_rng(6)
    n = 200
    X = np.column_stack([1.7e308 * rng.uniform(0.5, 1.0, n), rng.normal(size=n),
                         1e300 * rng.normal(size=n)])
    p = make_predictor("arx-thesis", 50, 0.002, stagger=False)
    _, fb = _replay(p, X, rng.normal(size=(n, 3)))
    assert fb == n - 21


def test_failed_refit_keeps_the_previous_model():
    """Too few rows for the regression: WindowedARX._refit catches the fit's error and keeps
    what it had; the kernel's refit reports EV_FAILED and keeps it too."""
    X, F = _minjerk(n=60, still_axis=False)
    p = make_predictor("arx-thesis", 50, 0.002, stagger=True)
    p.reset(X[0])
    for k in range(8):                  # 8 samples: 3 regression rows < 6 parameters
        p.step(X[k], F[k])
    st = pack_arx(p)
    p._refit((0, 1, 2))
    assert p._models is None
    assert arx_refit(*st, 0, 3) == EV_FAILED and st[3][2] == 0
    for k in range(8, 60):              # a model exists after sample 22
        p.step(X[k], F[k])
        arx_step(*st, X[k], F[k], np.empty(3))
    assert p._models is not None
    before = [m.a.copy() for m in p._models]
    p._n, st[3][1] = 8, 8               # pretend a short window again: the fit fails
    p._refit((1,))
    assert arx_refit(*st, 1, 2) == EV_FAILED
    assert all(np.array_equal(b, m.a) for b, m in zip(before, p._models, strict=True))
    _assert_same_state(p, st, -1)


def test_packing_a_running_predictor_continues_identically():
    X, F, _ = _thesis_ch6_inputs()
    p = make_predictor("arx-thesis", 50, 0.002, stagger=True)
    _replay(p, X[:1200], F[:1200], check_state=False, pack_at=700)


@pytest.mark.parametrize("na,nb,nk", [(2, 2, 0), (0, 2, 1), (3, 1, 2)])
def test_other_qr_structures(na, nb, nk):
    X, F = _minjerk(n=800, still_axis=False)
    for stable_only in (False, True):
        p = WindowedARX(25, 0.002, spec=ARXSpec(na=na, nb=nb, nk=nk), window=200, refit=7,
                        stable_only=stable_only, stagger=True)
        _replay(p, X, F, check_state=False)


def test_non_finite_input_is_a_fault_and_changes_nothing():
    X, F = _minjerk(n=100, still_axis=False)
    p = make_predictor("arx-thesis", 50, 0.002)
    p.reset(X[0])
    st = pack_arx(p)
    xh = np.empty(3)
    for k in range(50):
        p.step(X[k], F[k])
        arx_step(*st, X[k], F[k], xh)
    saved = [a.copy() for a in st]
    for x, f in ((np.array([np.nan, 0, 0]), F[50]), (X[50], np.array([0, np.inf, 0])),
                 (np.array([1e308, 1e308, 0.0]), F[50])):       # the sum overflows: a fault
        with pytest.raises(CocarryError):
            p.step(x, f)
        assert arx_step(*st, x, f, xh) == 1
        assert all(np.array_equal(a, b) for a, b in zip(st, saved, strict=True))
    _assert_same_state(p, st, 50)


def test_pack_rejects_unsupported_predictors():
    with pytest.raises(CocarryError, match="'qr' solver without integrators"):
        pack_arx(make_predictor("arx", 50, 0.002))          # svd + integrator
    with pytest.raises(CocarryError, match="'qr' solver without integrators"):
        pack_arx(WindowedARX(50, spec=ARXSpec(na=2, nb=1, nk=1, integrators=1, solver="qr")))
    with pytest.raises(CocarryError, match="WindowedARX"):
        pack_arx(make_predictor("hold", 50, 0.002))
    with pytest.raises(CocarryError, match="reset"):
        pack_arx(make_predictor("arx-thesis", 50, 0.002))


def test_roots_within_decides_like_the_python_test():
    rng = np.random.default_rng(11)
    lim = 2.0 ** (1 / 50)
    for n in range(0, 7):
        for _ in range(300):
            a = rng.normal(0, 1.5, n) * rng.choice([0.1, 1.0, 3.0])
            radius = rng.choice([0.5, 1.0, lim, 1.5])
            assert _roots_within(a, radius) == roots_within(a, radius)
        for root in (lim - 1e-12, lim, lim + 1e-12):       # at the guard radius
            a = np.poly([root, 0.5, -0.3][: max(n, 1)])[1:]
            assert _roots_within(a, lim) == roots_within(a, lim)
    assert not _roots_within(np.array([np.nan, 0.1]), 1.0)
    assert not _roots_within(np.array([1e308, 1e308]), 0.5)


def test_kernels_are_cached_on_disk_like_the_other_kernels():
    """_gelsy_fit calls dgelsy by symbol name (no ctypes pointer), so it and the kernel
    calling it use numba's disk cache whenever the project's other kernels do."""
    cached = type(arx_mod._forecast_rows._cache).__name__
    assert type(arx_mod._gelsy_fit._cache).__name__ == cached
    assert type(arx_step._cache).__name__ == cached



def test_compiled_reset_equals_packing_a_reset_predictor():
    X, F, _ = _thesis_ch6_inputs()
    p = make_predictor("arx-thesis", 50, 0.002, stagger=True)
    p.reset(X[0])
    st = pack_arx(p)
    xh = np.empty(3)
    for k in range(800):
        arx_step(*st, X[k], F[k], xh)
    x0 = X[900]
    assert arx_reset(st[0], *st[3:], np.array([np.nan, 0.0, 0.0])) == 1
    assert arx_reset(st[0], *st[3:], x0) == 0
    p.reset(x0)
    fresh = pack_arx(p)
    assert all(np.array_equal(a, b) for a, b in zip(st, fresh, strict=True))
    # and it runs on identically
    for k in range(900, 1300):
        ref = p.step(X[k], F[k])
        arx_step(*st, X[k], F[k], xh)
        assert np.array_equal(xh, ref)


def test_warm_up_compiles_the_kernels():
    from cocarry.intention import _arx_kernel

    _arx_kernel.warm_up()
    assert arx_step.signatures and arx_refit.signatures and arx_reset.signatures
