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
Cost: the grid fit every ``refit`` samples (~70 µs on the development machine), spread by default
over the cycles after the refit instant (``spread``: one of its six stages per cycle, ≤ 25 µs
each; the new movement takes over 5 samples after its window was taken, its phase counted from
that window; ``spread = false`` fits within the refit cycle, as the thesis-era implementation
did); O(1) in the history length. Computed by
the compiled core (:mod:`cocarry.core.pred_minjerk`); ``minjerk-rates`` (:class:`MinJerkRates`)
also reports the fitted movement's velocity and acceleration now.
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core import pred_minjerk as core
from ..errors import CocarryError
from ._base import OnlinePredictor, guard_fields

__all__ = ["MinJerkPredictor", "MinJerkRates", "minjerk_profile"]


def minjerk_profile(tau):
    """``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` with τ clipped to [0, 1] (Flash & Hogan), elementwise
    (:func:`cocarry.core.pred_minjerk.profile`)."""
    t = np.asarray(tau, dtype=float)
    flat = np.ascontiguousarray(t.ravel())
    out = np.empty_like(flat)
    core.profile_many(flat, out)
    return out.reshape(t.shape) if t.ndim else float(out[0])


class MinJerkPredictor(OnlinePredictor):
    """See module docstring. Settings: ``window`` [s], ``points``, ``refit`` [samples],
    ``t_min``/``t_max`` [s] duration grid bounds, ``n_durations``, ``n_phases``,
    ``min_motion`` [m], ``spread`` (the fit's stages over the cycles after the refit instant)."""

    name = "minjerk"
    _rates = False

    def __init__(self, horizon, dt=DEFAULT_DT, window: float = 1.0, points: int = 40,
                 refit: int = 10, t_min: float = 0.4, t_max: float = 6.0, n_durations: int = 24,
                 n_phases: int = 20, min_motion: float = 0.005, spread: bool = True,
                 guard: bool = True, guard_memory: float = 2.0):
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
        if not isinstance(spread, (bool, np.bool_)):
            raise CocarryError(f"spread: must be true or false, got {spread!r}")
        self.spread = bool(spread)
        stages = core.STAGES
        # spread: as few stages per cycle as finish the fit before the next refit instant
        per_cycle = -(-stages // self.refit) if self.spread else stages
        step = max(1, self.n_win // self.points)
        idx = np.arange(self.n_win - 1, -1, -step)[::-1]        # subsample, newest included
        lag = (self.n_win - 1 - idx) * self.dt                   # age of each point [s]
        self._build("minjerk", core.MJ_PARAMS, core.MJ_STATE, n_win=self.n_win,
                    points=self.points, refit=self.refit, min_motion=self.min_motion,
                    rates=float(self._rates), per_cycle=per_cycle, idx=idx.shape, lag=lag.shape,
                    durations=self.durations.shape, phases=self.phases.shape,
                    W=(self.durations.shape[0], idx.shape[0], self.phases.shape[0]),
                    sxx=(self.durations.shape[0], self.phases.shape[0]),
                    hist=(self.n_win, 3), X=(idx.shape[0], 3),
                    **guard_fields(guard, guard_memory, self.horizon, self.dt))
        P = core.MJ_PARAMS
        P.set(self._p, "idx", idx)
        P.set(self._p, "lag", lag)
        P.set(self._p, "durations", self.durations)
        P.set(self._p, "phases", self.phases)
        core.coarse_tables(lag, self.durations, self.phases, P.view(self._p, "W"),
                           P.view(self._p, "sxx"))

    @property
    def fit(self) -> tuple[np.ndarray, float, float] | None:
        """The movement in use ``(Δ (3,) [m], T [s], τ now)`` — the phase at the last sample
        stepped, as the prediction uses it — or ``None`` before the first fit."""
        S = core.MJ_STATE
        if S.get(self._s, "have") == 0.0:
            return None
        v = S.get(self._s, "fit")
        age = int(S.get(self._s, "k")) - int(S.get(self._s, "fit_k"))
        return v[:3].copy(), float(v[3]), float(v[4] + (age * self.dt) / v[3])


class MinJerkRates(MinJerkPredictor):
    """``minjerk-rates``: the ``minjerk`` predictor that also reports the fitted movement's
    velocity and acceleration *now* (``velocity``, ``acceleration``, (3,) each, base frame),
    ``Δ s'(τ) / T`` and ``Δ s''(τ) / T²``, zero while no movement is fitted. With
    ``predictor.use = "rates"`` the pipeline moves ``p_d`` with this velocity (instead of the
    mean velocity over the horizon) and ``object.compensate_inertia = "predicted"`` uses this
    acceleration: feedforward from the movement model, not from the robot's own measured
    motion."""

    name = "minjerk-rates"
    reports_rates = True
    _rates = True
