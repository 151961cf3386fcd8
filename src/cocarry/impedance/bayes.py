"""``bayes``: the recursive Bayesian stiffness estimate of Yu et al. (thesis eqs. 3.18–3.28).

Model ``f = K (x_h − x)`` (eq. 3.18). Each sample gives a stiffness observation
``k_i = (f(t−1) − f(t)) / (ẋ(t) Δt)`` — eq. 3.20 prints ``/ẋ`` alone, which has units of damping;
with ``Δt`` it is ``−Δf / Δx``, exactly ``K`` when the intention is at rest. The observations are
taken as Gaussian ``k ~ N(μ, σ²)`` with known ``σ²`` and a Gaussian prior ``μ ~ N(μ0, σ0²)``; the
posterior after ``n`` observations is (eqs. 3.26–3.28)::

    μ_n = n σ0² / (n σ0² + σ²) · mean(k) + σ² / (n σ0² + σ²) · μ0,
    σ_n² = σ² σ0² / (n σ0² + σ²)

and ``μ_n ± σ_n`` is the interval estimate. Observations with ``|ẋ|`` below ``v_min`` are skipped
(the ratio is 0/0 there). Optional exponential forgetting (``memory`` seconds) turns ``n`` and
the mean into discounted sums so the estimate can follow a changing human; by default the update
is the paper's cumulative one.

What to expect (measured in ``cocarry experiment impedance``): the observation is really
``K + (D ẍ + M x⃛ − K ẋ_h − D ẍ_h)/ẋ``, a ratio whose denominator crosses zero, so its
distribution is heavy-tailed and its mean is dominated by samples near velocity reversals. The
method is reported honestly, not tuned to pass. The interval is then overconfident (the truth far
outside ``μ ± 3σ``); the batch :func:`cocarry.impedance.estimate` (and ``cocarry estimate``) warns
per axis when the data contradict the model (``_bayes_warnings``: model R², negative stiffness,
disagreeing halves of the record).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from .. import DEFAULT_DT
from .._validation import positive
from ..errors import CocarryError
from .base import CausalFilter, ImpedanceEstimate, OnlineEstimator

__all__ = ["BayesStiffness"]


class BayesStiffness(OnlineEstimator):
    """Online Bayesian stiffness (see the module docstring).

    Parameters
    ----------
    dt: sample time [s].
    mu0, sigma0: prior mean and standard deviation of the stiffness [N/m] (default 500, 500).
    sigma: standard deviation of one observation [N/m] (default 2000: Δf/Δx at 500 Hz with 0.2 N
        of sensor noise and 1 mm/s speed is that noisy).
    v_min: skip samples with speed below this [m/s] (default 0.01).
    memory: ``None`` (cumulative, the paper) or a forgetting time constant [s].
    cutoff: causal low-pass [Hz] on position and force before differencing (default 20 Hz).
    """

    name = "bayes"

    def __init__(self, dt: float = DEFAULT_DT, mu0: float = 500.0, sigma0: float = 500.0,
                 sigma: float = 2000.0, v_min: float = 0.01, memory: float | None = None,
                 cutoff: float = 20.0):
        super().__init__(dt)
        try:
            self.mu0 = float(mu0)
        except (TypeError, ValueError):
            raise CocarryError(f"mu0: must be a number, got {mu0!r}") from None
        if not np.isfinite(self.mu0) or self.mu0 < 0:
            raise CocarryError(f"mu0: the prior stiffness must be finite and >= 0 N/m (a human "
                               f"arm is not a negative spring), got {mu0}")
        self.sigma0 = positive(sigma0, "sigma0")
        self.sigma = positive(sigma, "sigma")
        self.v_min = positive(v_min, "v_min", allow_zero=True)
        self.memory = None if memory is None else positive(memory, "memory")
        cutoff = positive(cutoff, "cutoff")
        if cutoff >= 0.5 / self.dt:
            raise CocarryError(f"cutoff: {cutoff} Hz must be below Nyquist ({0.5 / self.dt} Hz)")
        self._sos = signal.butter(2, cutoff, "lowpass", fs=1 / self.dt, output="sos")
        self._lam = 1.0 if self.memory is None else float(np.exp(-self.dt / self.memory))
        self._filt = CausalFilter(self._sos, 6)
        self.reset()

    def _reset(self) -> None:
        """Back to the prior (:meth:`reset`)."""
        self._filt.reset()
        self._prev = None
        self.n = np.zeros(3)        # (discounted) number of observations
        self.total = np.zeros(3)    # (discounted) sum of observations
        self.total_sq = np.zeros(3)  # (discounted) sum of squared observations (consistency)

    def _step(self, x, f) -> ImpedanceEstimate:
        """One sample of position ``x`` (3,) [m] and force ``f`` (3,) [N] → posterior
        (:meth:`step`, input checked)."""
        u = np.concatenate([x, f])
        if self._prev is None:
            self._filt.reset(u)
            self._prev = u.copy()
        y = self._filt(u)
        dx = y[:3] - self._prev[:3]
        df = y[3:] - self._prev[3:]
        self._prev = y
        v = dx / self.dt
        use = np.abs(v) > self.v_min
        k = np.where(use, -df / np.where(use, dx, 1.0), 0.0)
        self.n = self._lam * self.n + use
        self.total = self._lam * self.total + k
        self.total_sq = self._lam * self.total_sq + k * k
        return self.estimate()

    def observation_std(self) -> np.ndarray:
        """Empirical standard deviation of the stiffness observations per axis [N/m] (NaN with
        fewer than two). The posterior assumes ``sigma``; if this is much larger, the interval
        ``μ_n ± σ_n`` is too narrow by about the ratio."""
        n = self.n
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self.total / n
            var = self.total_sq / n - mean**2
        return np.where(n >= 2, np.sqrt(np.maximum(var, 0.0) * n / np.maximum(n - 1, 1e-12)),
                        np.nan)

    def estimate(self) -> ImpedanceEstimate:
        """Posterior mean and standard deviation (eq. 3.28) per axis; mass/damping ``None``."""
        n, s2, s02 = self.n, self.sigma**2, self.sigma0**2
        mean_k = np.where(n > 0, self.total / np.maximum(n, 1e-12), 0.0)
        mu = (n * s02 * mean_k + s2 * self.mu0) / (n * s02 + s2)
        var = s2 * s02 / (n * s02 + s2)
        return ImpedanceEstimate(stiffness=mu, stiffness_std=np.sqrt(var))
