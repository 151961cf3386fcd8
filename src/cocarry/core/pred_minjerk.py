"""``minjerk`` / ``minjerk-rates``: fit a minimum-jerk movement to the recent motion, extrapolate.

Every ``refit`` samples (once ``points`` samples were seen) the last ``n_win`` positions,
subsampled at the rows ``idx`` (ages ``lag`` [s], newest included), are fitted with

    x(t) ≈ x0 + Δ · s((t − t0) / T),   s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ clipped to [0, 1])

over a grid of durations ``T`` and current phases ``τ_now``: for every cell the start ``x0``
and amplitude ``Δ`` (3-D) are the linear least squares of the centred data, and the cell with
the smallest residual wins (the first in C order on a tie); then five zoomed 7 × 7 grids around
the best cell (:func:`refit_grid`). The coarse grid's centred profiles do not depend on the data
and are computed once (:func:`coarse_tables`, in the parameters): a refit then costs one
multiply-add per point and axis for each of its cells. The six stages (coarse, five zooms) run at
the refit instant, or (``per_cycle`` < 6) a few per cycle over the following cycles, so that no
cycle pays for the whole fit: the new movement then takes over ``ceil(6 / per_cycle) − 1``
cycles after its window was taken, its phase counted from that window. Between refits the
phase advances with time. The prediction is ``x + Δ (s(τ + H dt / T) − s(τ))``, or ``x``
while no movement is fitted, the fit explains less than ``min_motion`` of motion or the movement
is over (``τ >= 1``). ``rates`` = 1
(``minjerk-rates``) also reports the fitted movement's velocity ``Δ s'(τ) / T`` and
acceleration ``Δ s''(τ) / T²`` now (zero without a movement).

After the model's step the cv fallback (``guard``, ``gring``;
:func:`~cocarry.core.pred_common.guard_apply`) may replace its prediction by cv's.
"""

from __future__ import annotations

import numpy as np

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dyn3, dynamic
from .pred_common import GUARD_FIELDS, HEADER, OUT, guard_apply, guard_reset
from .small import put

__all__ = ["MJ_PARAMS", "MJ_STATE", "STAGES", "coarse_tables", "minjerk_reset", "minjerk_step",
           "profile", "profile_many", "refit_grid"]
_OUT_N = OUT.size

MJ_PARAMS = Layout("minjerk.params", base=HEADER, **GUARD_FIELDS, n_win=1, points=1, refit=1,
                   min_motion=1,
                   rates=1, per_cycle=1, idx=dynamic(1), lag=dynamic(1), durations=dynamic(1),
                   phases=dynamic(1), W=dynamic(3), sxx=dynamic(2))
"""``per_cycle`` the fit's stages run per cycle (:data:`STAGES` = all at the refit instant; fewer
spread the fit over the following cycles); ``idx`` the subsampled history rows (0 = oldest of the
``n_win``), ``lag`` their ages [s];
``durations`` [s] and ``phases`` the coarse grid; ``W`` ``(nd, p, nph)`` and ``sxx``
``(nd, nph)`` its cells (:func:`coarse_tables`)."""

MJ_STATE = Layout("minjerk.state", gring=dynamic(1), newest=1, k=1, have=1, fit=5, fit_k=1,
                  stage=1, work_k=1,
                  total=1, zT=7, ztau=7, cand=5, hist=dynamic(2), X=dynamic(2))
"""``hist`` ``(n_win, 3)`` a ring of positions (``newest`` its last row), ``k`` samples seen;
``fit`` ``[Δ (3), T, τ]`` of the movement in use (``have`` = 1 once there is one), fitted to
the window taken at sample ``fit_k``. The fit in progress: its next ``stage`` (−1 = none), the
sample ``work_k`` of its window, ``X`` the centred window with sum of squares ``total``, the
next zoomed grid ``zT`` × ``ztau``, the best cell so far ``cand``."""

_P = MJ_PARAMS.ix
_S = MJ_STATE.ix
_O = OUT.ix


@jit
def profile(t):
    """``s(τ)`` of a scalar, τ clipped to [0, 1] (Flash & Hogan)."""
    t = min(max(t, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


@jit
def profile_many(tau, out):
    """``s(τ)`` of every element of the 1-D ``tau`` into ``out``."""
    for k in range(tau.shape[0]):
        out[k] = profile(tau[k])


@jit
def _weights(u, phases, w, sxx):
    """The centred profiles of the cells of one duration: ``w[k, j] = s(phases[j] − u[k]) −
    mean_k`` with ``u = lag / T``, and ``sxx[j] = Σ_k w[k, j]²``. They do not depend on the data,
    so the coarse grid's are computed once (:func:`coarse_tables`).

    Loops run over the points outside and the cells inside: every cell's sums are still taken
    in point order (the result of one cell alone), but the cells' independent sums overlap in
    the CPU (and vectorise) instead of each waiting for its own previous addition."""
    p, n = w.shape[0], w.shape[1]
    m = np.zeros(n)
    for k in range(p):
        for j in range(n):
            v = profile(phases[j] - u[k])
            w[k, j] = v
            m[j] += v
    for j in range(n):
        m[j] /= p
        sxx[j] = 0.0
    for k in range(p):
        for j in range(n):
            v = w[k, j] - m[j]
            w[k, j] = v
            sxx[j] += v * v


@jit
def _fits(Xc, total, w, sxx, resid, delta):
    """For every cell ``j`` of ``w`` ``(p, n)`` (:func:`_weights`) the least-squares amplitude
    ``delta[j]`` (3,) of its centred profile against the centred positions ``Xc`` ``(p, 3)``
    (``total`` their sum of squares) and the residual ``resid[j]``."""
    p, n = w.shape[0], w.shape[1]
    s0 = np.zeros(n)
    s1 = np.zeros(n)
    s2 = np.zeros(n)
    for k in range(p):
        x0, x1, x2 = Xc[k, 0], Xc[k, 1], Xc[k, 2]
        for j in range(n):
            v = w[k, j]
            s0[j] += v * x0
            s1[j] += v * x1
            s2[j] += v * x2
    for j in range(n):
        if sxx[j] > 1e-12:
            d0, d1, d2 = s0[j] / sxx[j], s1[j] / sxx[j], s2[j] / sxx[j]
            resid[j] = total - (s0[j] * d0 + s1[j] * d1 + s2[j] * d2)
        else:
            d0 = d1 = d2 = 0.0
            resid[j] = total
        delta[j, 0], delta[j, 1], delta[j, 2] = d0, d1, d2


@jit
def _lag_over(lag, T, u):
    for k in range(lag.shape[0]):
        u[k] = lag[k] / T


@jit
def coarse_tables(lag, durations, phases, W, sxx):
    """The coarse grid's cells: ``W`` ``(nd, p, nph)`` their centred profiles, ``sxx``
    ``(nd, nph)`` their sums of squares (:func:`_weights`)."""
    u = np.empty(lag.shape[0])
    for d in range(durations.shape[0]):
        _lag_over(lag, durations[d], u)
        _weights(u, phases, W[d], sxx[d])


@jit
def _centred(X, Xc):
    """``Xc = X − mean(X)`` (column means); returns the sum of squares of ``Xc``."""
    p = X.shape[0]
    xm = np.zeros(3)
    for k in range(p):
        for c in range(3):
            xm[c] += X[k, c]
    for c in range(3):
        xm[c] /= p
    total = 0.0
    for k in range(p):
        for c in range(3):
            v = X[k, c] - xm[c]
            Xc[k, c] = v
            total += v * v
    return total


@jit
def _linspace7(a, b, lo, hi, out):
    """``np.clip(np.linspace(a, b, 7), lo, hi)``."""
    step = (b - a) / 6.0
    for i in range(7):
        v = b if i == 6 else a + i * step
        out[i] = min(max(v, lo), hi)


@jit
def _best(resid):
    """The first minimum of ``resid`` ``(nd, nph)`` in C order."""
    bi = bj = 0
    rmin = resid[0, 0]
    for i in range(resid.shape[0]):
        for j in range(resid.shape[1]):
            if resid[i, j] < rmin:
                rmin, bi, bj = resid[i, j], i, j
    return bi, bj


@jit
def _stage(stage, Xc, total, lag, durations, phases, W, sxx, zT, ztau, cand):
    """Stage ``stage`` of the fit on the centred window ``Xc`` (``total`` its sum of squares):
    0 the coarse grid (its cells ``W``, ``sxx`` from :func:`coarse_tables`), 1–5 the zoomed
    7 × 7 grid ``zT`` × ``ztau``. Writes the stage's best cell ``[Δ (3), T, τ_now]`` to ``cand``
    and the next zoomed grid, around it, to ``zT``, ``ztau``."""
    p = Xc.shape[0]
    if stage == 0:
        Ts = durations
        taus = phases
        nd, nph = durations.shape[0], phases.shape[0]
        resid = np.empty((nd, nph))
        delta = np.empty((nd, nph, 3))
        for i in range(nd):
            _fits(Xc, total, W[i], sxx[i], resid[i], delta[i])
    else:                              # a zoomed grid: its cells depend on the best cell
        Ts = zT.copy()
        taus = ztau.copy()
        nd = nph = 7
        resid = np.empty((7, 7))
        delta = np.empty((7, 7, 3))
        w = np.empty((p, 7))
        zs = np.empty(7)
        u = np.empty(p)
        for i in range(7):
            _lag_over(lag, Ts[i], u)
            _weights(u, taus, w, zs)
            _fits(Xc, total, w, zs, resid[i], delta[i])
    bi, bj = _best(resid)
    for c in range(3):
        cand[c] = delta[bi, bj, c]
    T_best, tau_best = Ts[bi], taus[bj]
    cand[3], cand[4] = T_best, tau_best
    dT = (Ts[min(bi + 1, nd - 1)] - Ts[max(bi - 1, 0)]) / 2
    if dT == 0.0:
        dT = Ts[bi] * 0.1
    dtau = (taus[min(bj + 1, nph - 1)] - taus[max(bj - 1, 0)]) / 2
    if dtau == 0.0:
        dtau = 0.05
    _linspace7(T_best - dT, T_best + dT, durations[0], durations[-1], zT)
    _linspace7(tau_best - dtau, tau_best + dtau, 0.01, 1.0, ztau)


STAGES = 6
"""Stages of one fit: the coarse grid and five zoomed grids."""


@jit
def refit_grid(X, lag, durations, phases, W, sxx, best_delta):
    """The whole fit of the module docstring on the subsampled window ``X`` ``(p, 3)`` (oldest
    first) with ages ``lag``: the :data:`STAGES` stages of :func:`_stage` in a row. Writes ``Δ``
    to ``best_delta`` (3,) and returns ``(T, τ_now)``."""
    Xc = np.empty((X.shape[0], 3))
    total = _centred(X, Xc)
    zT = np.empty(7)
    ztau = np.empty(7)
    cand = np.empty(5)
    for stage in range(STAGES):
        _stage(stage, Xc, total, lag, durations, phases, W, sxx, zT, ztau, cand)
    put(best_delta, cand[:3])
    return cand[3], cand[4]


@jit
def _minjerk_model_reset(p, s, x0):
    hist = dyn2(s, _S.hist)
    for r in range(hist.shape[0]):
        put(hist[r], x0)
    s[_S.newest] = hist.shape[0] - 1
    s[_S.k] = 0.0
    s[_S.have] = 0.0
    s[_S.fit] = 0.0
    s[_S.fit_k] = 0.0
    s[_S.stage] = -1.0
    s[_S.work_k] = 0.0


@jit
def _minjerk_model_step(p, s, x, f, out):
    hist = dyn2(s, _S.hist)
    nw = hist.shape[0]
    i = (int(s[_S.newest]) + 1) % nw
    s[_S.newest] = i
    put(hist[i], x)
    k = int(s[_S.k]) + 1
    s[_S.k] = k
    refit = int(p[_P.refit])
    fit = s[_S.fit]
    Xc = dyn2(s, _S.X)
    if k >= p[_P.points] and k % refit == 0:       # a refit instant: take the window
        idx = dyn1(p, _P.idx)
        X = np.empty((idx.shape[0], 3))
        for j in range(idx.shape[0]):
            put(X[j], hist[(i + 1 + int(idx[j])) % nw])
        s[_S.total] = _centred(X, Xc)
        s[_S.stage] = 0.0
        s[_S.work_k] = k
    if s[_S.stage] >= 0.0:                          # the fit's stages due this cycle
        n_stages = int(p[_P.per_cycle])
        for _ in range(n_stages):
            st = int(s[_S.stage])
            _stage(st, Xc, s[_S.total], dyn1(p, _P.lag), dyn1(p, _P.durations),
                   dyn1(p, _P.phases), dyn3(p, _P.W), dyn2(p, _P.sxx), s[_S.zT], s[_S.ztau],
                   s[_S.cand])
            if st == STAGES - 1:                    # done: the new movement takes over
                put(fit, s[_S.cand])
                s[_S.fit_k] = s[_S.work_k]
                s[_S.have] = 1.0
                s[_S.stage] = -1.0
                break
            s[_S.stage] = st + 1.0
    rated = p[_P.rates] != 0.0
    if rated:
        out[_O.rates] = 1.0
    xh = out[_O.x_hat]
    put(xh, x)
    if s[_S.have] == 0.0:
        return
    dt = p[_P.dt]
    T = fit[3]
    tau = fit[4] + ((k - int(s[_S.fit_k])) * dt) / T   # the phase advances since the window
    nrm = np.sqrt(fit[0] * fit[0] + fit[1] * fit[1] + fit[2] * fit[2])
    if nrm < p[_P.min_motion] or tau >= 1.0:
        return
    ds = profile(tau + (p[_P.horizon] * dt) / T) - profile(tau)
    for c in range(3):
        xh[c] = x[c] + fit[c] * ds
    if rated and tau >= 0.0:
        # s'(τ) / T and s''(τ) / T² of s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
        u = 1.0 - tau
        v = 30.0 * tau * tau * u * u / T
        a = 60.0 * tau * u * (1.0 - 2.0 * tau) / (T * T)
        vel = out[_O.velocity]
        acc = out[_O.acceleration]
        for c in range(3):
            vel[c] = fit[c] * v
            acc[c] = fit[c] * a


@jit
def minjerk_reset(p, s, x0):
    _minjerk_model_reset(p, s, x0)
    guard_reset(dyn1(s, _S.gring), x0)


@jit
def minjerk_step(p, s, x, f, out):
    """One sample: the model's prediction, then the cv fallback
    (:func:`~cocarry.core.pred_common.guard_apply`, when ``guard`` is on)."""
    _minjerk_model_step(p, s, x, f, out)
    guard_apply(p[_P.guard], p[_P.guard_lam], dyn1(s, _S.gring), x, out[_O.x_hat])


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of minjerk / minjerk-rates
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            minjerk_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            minjerk_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
