"""``minjerk``: our physically grounded predictor — fit a minimum-jerk movement to the recent
motion and extrapolate it (the idea of minimum-jerk intention estimators for hand guiding, e.g.
Corteville et al., ICRA 2007: humans move point-to-point with a minimum-jerk profile, so the
observed start of a movement tells where and when it will end).

Every ``refit`` samples we fit, to the last ``window`` seconds of positions (subsampled to at most
``points`` samples), the model

    x(t) ≈ x0 + Δ · s((t − t0) / T),   s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ clipped to [0, 1])

with the start ``x0`` and amplitude ``Δ`` (3-D, linear least squares) for every duration ``T`` and
current phase ``τ_now`` on a grid (``T`` geometric from ``t_min`` to ``t_max``; phases 0.05…1),
and keep the best. The prediction is ``x(t) + Δ (s(τ_now + H·dt/T) − s(τ_now))`` — continuous
with the measurement, and it stops where the fitted movement ends (constant velocity does not).
While the fit explains too little motion (``|Δ| < min_motion``) it holds the position. The
force is not used: the motion itself carries the intention, and it has no unknown admittance.
Cost: a vectorised grid fit every ``refit`` samples; O(1) in the history length.
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..errors import CocarryError
from ._base import OnlinePredictor, Ring

__all__ = ["MinJerkPredictor", "minjerk_profile"]


def minjerk_profile(tau):
    """``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` with τ clipped to [0, 1] (Flash & Hogan)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


class MinJerkPredictor(OnlinePredictor):
    """See module docstring. Settings: ``window`` [s], ``points``, ``refit`` [samples],
    ``t_min``/``t_max`` [s] duration grid bounds, ``n_durations``, ``n_phases``,
    ``min_motion`` [m]."""

    name = "minjerk"

    def __init__(self, horizon, dt=DEFAULT_DT, window: float = 1.0, points: int = 40,
                 refit: int = 5, t_min: float = 0.4, t_max: float = 6.0, n_durations: int = 14,
                 n_phases: int = 12, min_motion: float = 0.005):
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

    def _reset(self, x0):
        self._hist = Ring(self.n_win, x0)
        self._k = 0
        self._fit = None  # (delta (3,), T, tau_now)

    def _refit(self):
        X = self._hist.ordered()[self._idx]                      # (p, 3), oldest first
        T = self.durations[:, None, None]                        # (D, 1, 1)
        tau_now = self.phases[None, :, None]                     # (1, P, 1)
        tau = tau_now - self._lag[None, None, :] / T             # (D, P, p)
        s = minjerk_profile(tau)
        s_mean = s.mean(axis=2, keepdims=True)
        sc = s - s_mean
        Xc = X - X.mean(axis=0)
        sxx = np.einsum("dpk,dpk->dp", sc, sc)
        sxy = np.einsum("dpk,kc->dpc", sc, Xc)                   # (D, P, 3)
        ok = sxx > 1e-12
        delta = np.where(ok[..., None], sxy / np.where(ok, sxx, 1.0)[..., None], 0.0)
        # residual = |Xc|² − Σ_c sxy²/sxx
        explained = np.where(ok, np.einsum("dpc,dpc->dp", sxy, delta), 0.0)
        resid = np.sum(Xc**2) - explained
        i, j = np.unravel_index(int(np.argmin(resid)), resid.shape)
        self._fit = (delta[i, j], float(self.durations[i]), float(self.phases[j]))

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
