"""``minjerk``: our physically grounded predictor — fit a minimum-jerk movement to the recent
motion and extrapolate it (the idea of minimum-jerk intention estimators for hand guiding, e.g.
Corteville et al., ICRA 2007: humans move point-to-point with a minimum-jerk profile, so the
observed start of a movement tells where and when it will end).

Every ``refit`` samples we fit, to the last ``window`` seconds of positions (subsampled to at most
``points`` samples), the model

    x(t) ≈ x0 + Δ · s((t − t0) / T),   s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ clipped to [0, 1])

with the start ``x0`` and amplitude ``Δ`` (3-D, linear least squares) for every duration ``T`` and
current phase ``τ_now`` on a grid (``T`` geometric from ``t_min`` to ``t_max``; phases 0.05…1),
refined five times on a zoomed 7×7 grid around the best cell, and keep the best. The
prediction is ``x(t) + Δ (s(τ_now + H·dt/T) − s(τ_now))`` — continuous with the
measurement, and it stops where the fitted movement ends (constant velocity does not).
While the fit explains too little motion (``|Δ| < min_motion``) it holds the position. The
force is not used: the motion itself carries the intention, and it has no unknown admittance.
Cost: the grid fit every ``refit`` samples (compiled: ~0.1 ms instead of 1–2 ms of numpy, which
overran the 2 ms cycle on those samples; :func:`_refit_grid`); O(1) in the history length.
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core.jit import jit
from ..errors import CocarryError
from ._base import OnlinePredictor, Ring

__all__ = ["MinJerkPredictor", "minjerk_profile"]


def minjerk_profile(tau):
    """``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` with τ clipped to [0, 1] (Flash & Hogan)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


@jit
def _profile1(t):
    t = min(max(t, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


@jit
def _score_grid(X, lag, durations, phases, resid, delta):
    """The minimum-jerk fit on a grid: for every (duration, phase) the least-squares
    amplitude ``delta[d, j]`` (3,) of the centred profile against the centred positions and the
    residual ``resid[d, j]`` (sum of squares left)."""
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
                v = _profile1(phases[j] - lag[k] / T)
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
def _refit_grid(X, lag, durations, phases, best_delta):
    """:meth:`MinJerkPredictor._refit`: the coarse (duration, phase) grid, then five zoomed 7 x 7
    grids around the best cell. Writes the amplitude to ``best_delta`` (3,) and returns
    ``(T, tau_now)``. Hand-written because the numpy version (the same arithmetic on
    (24, 20, 40) arrays, six passes) cost 1–2 ms every ``refit`` samples: most of a 2 ms cycle."""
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
        for i in range(nd):            # first minimum in C order, like np.argmin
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


class MinJerkPredictor(OnlinePredictor):
    """See module docstring. Settings: ``window`` [s], ``points``, ``refit`` [samples],
    ``t_min``/``t_max`` [s] duration grid bounds, ``n_durations``, ``n_phases``,
    ``min_motion`` [m]."""

    name = "minjerk"

    def __init__(self, horizon, dt=DEFAULT_DT, window: float = 1.0, points: int = 40,
                 refit: int = 10, t_min: float = 0.4, t_max: float = 6.0, n_durations: int = 24,
                 n_phases: int = 20, min_motion: float = 0.005):
        super().__init__(horizon, dt)
        self.window = positive(window, "window")
        self.n_win = max(int(round(self.window / self.dt)), 4)
        for name, val, low in (("points", points, 4), ("refit", refit, 1),
                               ("n_durations", n_durations, 1), ("n_phases", n_phases, 2)):
            if isinstance(val, bool) or int(val) != val or val < low:
                raise CocarryError(f"{name}: must be an integer >= {low}, got {val!r}")
        self.points, self.refit = int(points), int(refit)
        t_min, t_max = positive(t_min, "t_min"), positive(t_max, "t_max")
        if t_max <= t_min:
            raise CocarryError(f"t_max ({t_max}) must exceed t_min ({t_min})")
        self.durations = np.geomspace(t_min, t_max, int(n_durations))
        self.phases = np.linspace(0.05, 1.0, int(n_phases))
        self.min_motion = positive(min_motion, "min_motion", allow_zero=True)
        step = max(1, self.n_win // self.points)
        self._idx = np.arange(self.n_win - 1, -1, -step)[::-1]  # subsample, newest included
        self._lag = (self.n_win - 1 - self._idx) * self.dt      # age of each point [s]
        self._lag = np.ascontiguousarray(self._lag, dtype=float)

    def _reset(self, x0):
        self._hist = Ring(self.n_win, x0)
        self._k = 0
        self._fit = None  # (delta (3,), T, tau_now)

    def _refit(self):
        """Coarse grid over (T, τ_now), then five zoomed 7×7 grids around the best cell
        (compiled, :func:`_refit_grid`; ``tests/intention/test_predictors.py`` keeps the
        numpy version it replaced as its reference)."""
        X = np.ascontiguousarray(self._hist.ordered()[self._idx])   # (p, 3), oldest first
        delta = np.empty(3)
        T, tau = _refit_grid(X, self._lag, self.durations, self.phases, delta)
        self._fit = (delta, float(T), float(tau))

    def _step(self, x, f):
        self._hist.push(x)
        self._k += 1
        if self._k >= self.points and self._k % self.refit == 0:
            self._refit()
        if self._fit is None:
            return x.copy()
        delta, T, tau_now = self._fit
        # phase advances between refits
        tau = tau_now + (self._k % self.refit) * self.dt / T
        if np.linalg.norm(delta) < self.min_motion or tau >= 1.0:
            return x.copy()
        ds = minjerk_profile(tau + self.horizon * self.dt / T) - minjerk_profile(tau)
        return x + delta * ds
