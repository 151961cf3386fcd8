"""Replay tests: the compiled minjerk / minjerk-rates step (intention/_minjerk_kernel.py) equals
MinJerkPredictor / MinJerkRates.

The Python classes are the reference. Both are driven with the same (x, f) sequences and every
prediction, rate, fit and history must be the same bits at every step: the kernel runs the same
float operations in the same order, the same compiled grid fit, numpy's BLAS ddot for the norm and
libm pow for the powers, so nothing but bit equality is accepted.
"""

import functools

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.intention._minjerk_kernel import (
    _profile_pow,
    mj_reset,
    mj_step,
    pack_minjerk,
)
from cocarry.intention.arx import WindowedARX
from cocarry.intention.minjerk import MinJerkPredictor
from cocarry.system.components import _minjerk_rates_class

RATES = _minjerk_rates_class()
DT = 0.002


def _make(rates, horizon=50, **settings):
    return (RATES if rates else MinJerkPredictor)(horizon, DT, **settings)


def _point_to_point(n=2500, seed=0, moves=((0.3, 0.6, 1.2, (0.3, -0.2, 0.1)),
                                           (2.6, 1.0, 0.8, (-0.1, 0.25, 0.0))), noise=2e-5):
    """Positions of min-jerk moves (start [s], duration [s], hold, amplitude) from a start
    point, plus sensor-like noise; forces of the same shape (unused by the predictor)."""
    t = np.arange(n) * DT
    X = np.tile([0.6, -0.2, 0.45], (n, 1))
    for t0, T, _hold, amp in moves:
        s = np.clip((t - t0) / T, 0.0, 1.0)
        X = X + np.outer(s**3 * (10 - 15 * s + 6 * s * s), amp)
    rng = np.random.default_rng(seed)
    X = X + noise * rng.standard_normal(X.shape)
    F = 5.0 * rng.standard_normal(X.shape)
    return X, F


@functools.cache
def _recorded():
    """(tcp, force) of a short closed-loop run of the assistance (d) configuration on mjt1."""
    from cocarry.experiments import assistance as A
    from cocarry.system.runner import run_scenario

    label = "cand: as above with D 10 and rot D 1"
    scen = A._scenario("mjt1", label, A.BEST_CANDIDATES[label]).replace(duration=3.0)
    log = run_scenario(scen, engine="python").log          # the reference loop
    return log["tcp"].copy(), log["force"].copy()


def _assert_same_state(p, st, k):
    ipar, fpar, idx, lag, durations, phases, istate, hist, fit, rates = st
    assert istate[0] == p._hist.i and istate[1] == p._k, k
    assert np.array_equal(hist, p._hist.buf), k
    assert bool(istate[2]) == (p._fit is not None), k
    if p._fit is not None:
        delta, T, tau = p._fit
        assert np.array_equal(fit[:3], delta) and fit[3] == T and fit[4] == tau, k
    if ipar[4]:
        assert np.array_equal(rates[:3], p.velocity), k
        assert np.array_equal(rates[3:], p.acceleration), k


def _replay(p, X, F, pack_at=0):
    """Drive ``p`` and its packed kernel with the same inputs; assert equal outputs and state
    every step. Returns counts of the branches taken: refits, held (x_hat = x with a fit),
    moving (x_hat != x), tau >= 1 while the fit's motion is large enough."""
    p.reset(X[0])
    for k in range(pack_at):
        p.step(X[k], F[k])
    st = pack_minjerk(p)
    xh = np.empty(3)
    seen = {"refit": 0, "held": 0, "moving": 0, "tau_ge_1": 0, "small": 0}
    for k in range(pack_at, len(X)):
        ref = p.step(X[k], F[k])
        assert mj_step(*st, X[k], F[k], xh) == 0
        assert np.array_equal(xh, ref), (k, xh, ref)
        _assert_same_state(p, st, k)
        seen["refit"] += int(st[6][3])
        if p._fit is not None:
            delta, T, tau_now = p._fit
            tau = tau_now + (p._k % p.refit) * p.dt / T
            small = np.linalg.norm(delta) < p.min_motion
            seen["small"] += int(small)
            seen["tau_ge_1"] += int(not small and tau >= 1.0)
            seen["held" if np.array_equal(ref, X[k]) else "moving"] += 1
    return seen


@pytest.mark.parametrize("rates", [False, True])
def test_replay_recorded_closed_loop_run(rates):
    X, F = _recorded()
    for settings in ({"window": 0.2, "points": 20}, {"window": 0.5, "points": 25}):
        seen = _replay(_make(rates, **settings), X, F)
        assert seen["refit"] > 100 and seen["moving"] > 500, seen


@pytest.mark.parametrize("rates", [False, True])
@pytest.mark.parametrize("settings", [
    {},                                             # defaults: 1 s window, 40 points, refit 10
    {"window": 0.2, "points": 20},                  # the (d) settings
    {"window": 0.5, "points": 25, "refit": 1},      # refit every sample
    {"window": 0.3, "points": 7, "refit": 7, "n_durations": 5, "n_phases": 3},
    {"window": 0.01, "points": 40, "refit": 3},     # n_win 5 < points: every sample, late fit
    {"window": 0.0001, "points": 4, "refit": 2, "t_min": 0.1, "t_max": 0.3},   # n_win = 4
])
def test_replay_point_to_point_moves(rates, settings):
    X, F = _point_to_point()
    seen = _replay(_make(rates, **settings), X, F)
    assert seen["refit"] > 0 and seen["moving"] > 0, seen


@pytest.mark.parametrize("rates", [False, True])
def test_replay_at_rest_holds_the_position(rates):
    # exactly at rest: every fit has delta = 0 (sxx > 0 but no motion) -> x_hat = x, no rates
    X = np.tile([0.7, 0.1, 0.3], (400, 1))
    F = np.zeros_like(X)
    p = _make(rates, window=0.2, points=20)
    seen = _replay(p, X, F)
    assert seen["refit"] > 10 and seen["moving"] == 0 and seen["small"] > 300, seen
    # at rest with sensor noise: fits of the noise, some below min_motion, some above
    Xn, Fn = _point_to_point(n=600, moves=(), noise=1e-4)
    seen = _replay(_make(rates, window=0.2, points=20), Xn, Fn)
    assert seen["small"] > 0 and seen["moving"] > 0, seen


@pytest.mark.parametrize("rates", [False, True])
def test_replay_min_motion_edge(rates):
    # min_motion set to exactly the norm of one fit's amplitude: that fit is neither "small"
    # (norm < min_motion is False) nor excluded from the rates (norm >= min_motion is True)
    X, F = _point_to_point(n=900, moves=((0.3, 0.5, 0.0, (0.004, 0.003, 0.0)),), noise=0.0)
    p = _make(rates, window=0.2, points=20, min_motion=0.0)
    p.reset(X[0])
    norms = []
    for k in range(len(X)):
        p.step(X[k], F[k])
        if p._fit is not None and p._k % p.refit == 0:
            norms.append(float(np.linalg.norm(p._fit[0])))
    edge = sorted(set(norms))[len(set(norms)) // 2]
    for mm in (edge, np.nextafter(edge, 1.0), 0.0):
        q = _make(rates, window=0.2, points=20, min_motion=mm)
        seen = _replay(q, X, F)
        assert seen["refit"] > 0
    # the edge value: some fits pass exactly at equality, the next float up rejects them
    q = _make(rates, window=0.2, points=20, min_motion=edge)
    q.reset(X[0])
    at_edge = 0
    for k in range(len(X)):
        q.step(X[k], F[k])
        if q._fit is not None and np.linalg.norm(q._fit[0]) == edge:
            at_edge += 1
    assert at_edge >= 1


@pytest.mark.parametrize("rates", [False, True])
def test_replay_tau_reaches_one_between_refits(rates):
    # short moves and a slow refit schedule: the phase runs past 1 between refits (x_hat = x
    # with a large fit, rates zero), and fits at tau_now = 1.0 exactly after the move
    X, F = _point_to_point(n=1500, moves=((0.2, 0.45, 0.0, (0.2, 0.1, -0.1)),
                                          (1.6, 0.4, 0.0, (-0.15, 0.0, 0.1))), noise=1e-6)
    p = _make(rates, window=0.5, points=25, refit=60, t_min=0.3)
    seen = _replay(p, X, F)
    assert seen["tau_ge_1"] > 20 and seen["moving"] > 20, seen


def test_pack_mid_run_and_reset():
    X, F = _point_to_point(n=800)
    for rates in (False, True):
        assert _replay(_make(rates, window=0.2, points=20), X, F, pack_at=333)["moving"] > 0
    # mj_reset = predictor.reset
    p = _make(True, window=0.2, points=20)
    p.reset(X[0])
    st = pack_minjerk(p)
    xh = np.empty(3)
    for k in range(300):
        mj_step(*st, X[k], F[k], xh)
    x0 = X[500]
    assert mj_reset(st[0], st[6], st[7], st[8], st[9], x0) == 0
    p.reset(x0)
    _assert_same_state(p, st, -1)
    fresh = pack_minjerk(p)
    for a, b in zip(st, fresh, strict=True):
        assert np.array_equal(a, b)
    assert mj_reset(st[0], st[6], st[7], st[8], st[9], np.array([np.nan, 0.0, 0.0])) == 1
    assert np.array_equal(st[7], fresh[7])


@pytest.mark.parametrize("bad", ["x", "f"])
def test_non_finite_input_is_rejected_without_changing_state(bad):
    X, F = _point_to_point(n=200)
    p = _make(True, window=0.2, points=20)
    p.reset(X[0])
    st = pack_minjerk(p)
    xh = np.full(3, 7.0)
    for k in range(150):
        p.step(X[k], F[k])
        mj_step(*st, X[k], F[k], xh)
    before = [a.copy() for a in st]
    x, f = X[150].copy(), F[150].copy()
    (x if bad == "x" else f)[1] = np.inf
    with pytest.raises(CocarryError, match="non-finite"):
        p.step(x, f)
    out = xh.copy()
    assert mj_step(*st, x, f, xh) == 1
    assert np.array_equal(xh, out)
    for a, b in zip(st, before, strict=True):
        assert np.array_equal(a, b)
    _assert_same_state(p, st, 150)


def test_pack_rejects_unsupported_predictors():
    class Other(MinJerkPredictor):
        pass

    with pytest.raises(CocarryError, match="MinJerkPredictor .minjerk. and MinJerkRates"):
        pack_minjerk(Other(50, DT))
    with pytest.raises(CocarryError, match="got WindowedARX"):
        pack_minjerk(WindowedARX(50))
    with pytest.raises(CocarryError, match="reset"):
        pack_minjerk(_make(True))


def test_norm_and_powers_are_numpys():
    # the library facts the kernel relies on, checked on this machine's numpy: np.linalg.norm
    # of a (3,) vector is sqrt(BLAS ddot), and the profile's t**3 is libm pow, which differs
    # from t*t*t on some inputs (so the kernel must not multiply)
    import math

    import numba

    from cocarry._mujoco_c import ddot
    from cocarry.intention.minjerk import minjerk_profile

    @numba.njit
    def norms(V, out):
        for r in range(V.shape[0]):
            v = V[r].copy()
            out[r] = math.sqrt(ddot(3, v.ctypes, 1, v.ctypes, 1))

    rng = np.random.default_rng(4)
    V = rng.standard_normal((20000, 3)) * 10.0 ** rng.uniform(-6, 2, (20000, 1))
    got = np.empty(len(V))
    norms(V, got)
    assert np.array_equal(got, [np.linalg.norm(v) for v in V])

    t = np.random.default_rng(3).random(4000)
    ref = np.array([minjerk_profile(float(v)) for v in t])
    got = np.array([_profile_pow(float(v), 3.0) for v in t])
    assert np.array_equal(ref, got)
    cube = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    assert np.any(cube != ref)      # the multiplication would not be the same bits
