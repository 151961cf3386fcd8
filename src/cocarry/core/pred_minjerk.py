"""``minjerk`` / ``minjerk-rates``: fit a minimum-jerk movement to the recent motion, extrapolate.

Every ``refit`` samples (once ``points`` samples were seen) the last ``n_win`` positions,
subsampled at the rows ``idx`` (ages ``lag`` [s], newest included), are fitted with

    x(t) ≈ x0 + Δ · s((t − t0) / T),   s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ clipped to [0, 1])

over a grid of durations ``T`` and current phases ``τ_now``: for every cell the start ``x0``
and amplitude ``Δ`` (3-D) are the linear least squares of the centred data, and the cell with
the smallest residual wins (the first in C order on a tie); then five zoomed 7 × 7 grids around
the best cell (:func:`refit_grid`). Between refits the phase advances with time. The prediction
is ``x + Δ (s(τ + H dt / T) − s(τ))``, or ``x`` while no movement is fitted, the fit explains
less than ``min_motion`` of motion or the movement is over (``τ >= 1``). ``rates`` = 1
(``minjerk-rates``) also reports the fitted movement's velocity ``Δ s'(τ) / T`` and
acceleration ``Δ s''(τ) / T²`` now (zero without a movement).
"""

from __future__ import annotations

import numpy as np

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dynamic
from .pred_common import HEADER, OUT
from .small import put

__all__ = ["MJ_PARAMS", "MJ_STATE", "minjerk_reset", "minjerk_step", "profile", "profile_many",
           "refit_grid"]
_OUT_N = OUT.size

MJ_PARAMS = Layout("minjerk.params", base=HEADER, n_win=1, points=1, refit=1, min_motion=1,
                   rates=1, idx=dynamic(1), lag=dynamic(1), durations=dynamic(1),
                   phases=dynamic(1))
"""``idx`` the subsampled history rows (0 = oldest of the ``n_win``), ``lag`` their ages [s];
``durations`` [s] and ``phases`` the coarse grid."""

MJ_STATE = Layout("minjerk.state", newest=1, k=1, have=1, fit=5, hist=dynamic(2),
                  X=dynamic(2))
"""``hist`` ``(n_win, 3)`` a ring of positions (``newest`` its last row), ``k`` samples seen;
``fit`` ``[Δ (3), T, τ_now]`` of the last refit (``have`` = 1 once there is one); ``X`` the
subsampled window (scratch)."""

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
def _score_grid(X, lag, durations, phases, resid, delta):
    """For every (duration, phase) the least-squares amplitude ``delta[d, j]`` (3,) of the
    centred profile against the centred positions and the residual ``resid[d, j]``."""
    p = X.shape[0]
    xm = np.zeros(3)
    for k in range(p):
        for c in range(3):
            xm[c] += X[k, c]
    for c in range(3):
        xm[c] /= p
    Xc = np.empty((p, 3))
    total = 0.0
    for k in range(p):
        for c in range(3):
            v = X[k, c] - xm[c]
            Xc[k, c] = v
            total += v * v
    sc = np.empty(p)
    for d in range(durations.shape[0]):
        T = durations[d]
        for j in range(phases.shape[0]):
            m = 0.0
            for k in range(p):
                v = profile(phases[j] - lag[k] / T)
                sc[k] = v
                m += v
            m /= p
            sxx = 0.0
            s0 = s1 = s2 = 0.0
            for k in range(p):
                v = sc[k] - m
                sxx += v * v
                s0 += v * Xc[k, 0]
                s1 += v * Xc[k, 1]
                s2 += v * Xc[k, 2]
            if sxx > 1e-12:
                d0, d1, d2 = s0 / sxx, s1 / sxx, s2 / sxx
                resid[d, j] = total - (s0 * d0 + s1 * d1 + s2 * d2)
            else:
                d0 = d1 = d2 = 0.0
                resid[d, j] = total
            delta[d, j, 0], delta[d, j, 1], delta[d, j, 2] = d0, d1, d2


@jit
def _linspace7(a, b, lo, hi, out):
    """``np.clip(np.linspace(a, b, 7), lo, hi)``."""
    step = (b - a) / 6.0
    for i in range(7):
        v = b if i == 6 else a + i * step
        out[i] = min(max(v, lo), hi)


@jit
def refit_grid(X, lag, durations, phases, best_delta):
    """The fit of the module docstring on the subsampled window ``X`` ``(p, 3)`` (oldest
    first) with ages ``lag``: the coarse grid, then five zoomed 7 × 7 grids around the best
    cell. Writes ``Δ`` to ``best_delta`` (3,) and returns ``(T, τ_now)``."""
    Ts = durations.copy()
    taus = phases.copy()
    lo_T, hi_T = durations[0], durations[-1]
    T_best = tau_best = 0.0
    for _stage in range(6):
        nd, nph = Ts.shape[0], taus.shape[0]
        resid = np.empty((nd, nph))
        delta = np.empty((nd, nph, 3))
        _score_grid(X, lag, Ts, taus, resid, delta)
        bi = bj = 0
        rmin = resid[0, 0]
        for i in range(nd):            # the first minimum in C order
            for j in range(nph):
                if resid[i, j] < rmin:
                    rmin, bi, bj = resid[i, j], i, j
        for c in range(3):
            best_delta[c] = delta[bi, bj, c]
        T_best, tau_best = Ts[bi], taus[bj]
        dT = (Ts[min(bi + 1, nd - 1)] - Ts[max(bi - 1, 0)]) / 2
        if dT == 0.0:
            dT = Ts[bi] * 0.1
        dtau = (taus[min(bj + 1, nph - 1)] - taus[max(bj - 1, 0)]) / 2
        if dtau == 0.0:
            dtau = 0.05
        newT = np.empty(7)
        newtau = np.empty(7)
        _linspace7(T_best - dT, T_best + dT, lo_T, hi_T, newT)
        _linspace7(tau_best - dtau, tau_best + dtau, 0.01, 1.0, newtau)
        Ts, taus = newT, newtau
    return T_best, tau_best


@jit
def minjerk_reset(p, s, x0):
    hist = dyn2(s, _S.hist)
    for r in range(hist.shape[0]):
        put(hist[r], x0)
    s[_S.newest] = hist.shape[0] - 1
    s[_S.k] = 0.0
    s[_S.have] = 0.0
    s[_S.fit] = 0.0


@jit
def minjerk_step(p, s, x, f, out):
    hist = dyn2(s, _S.hist)
    nw = hist.shape[0]
    i = (int(s[_S.newest]) + 1) % nw
    s[_S.newest] = i
    put(hist[i], x)
    k = int(s[_S.k]) + 1
    s[_S.k] = k
    refit = int(p[_P.refit])
    fit = s[_S.fit]
    if k >= p[_P.points] and k % refit == 0:
        idx = dyn1(p, _P.idx)
        X = dyn2(s, _S.X)
        for j in range(idx.shape[0]):
            put(X[j], hist[(i + 1 + int(idx[j])) % nw])
        T, tau = refit_grid(X, dyn1(p, _P.lag), dyn1(p, _P.durations), dyn1(p, _P.phases),
                            fit[0:3])
        fit[3] = T
        fit[4] = tau
        s[_S.have] = 1.0
    rated = p[_P.rates] != 0.0
    if rated:
        out[_O.rates] = 1.0
    xh = out[_O.x_hat]
    put(xh, x)
    if s[_S.have] == 0.0:
        return
    dt = p[_P.dt]
    T = fit[3]
    tau = fit[4] + ((k % refit) * dt) / T       # the phase advances between refits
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
