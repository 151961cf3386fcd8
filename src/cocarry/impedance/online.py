"""``online``: recursive least squares on band-passed signals — an online estimator that works.

Why it works (``docs/impedance.md`` has the long version): the human force is
``f = K (x_h − x) + D (ẋ_h − ẋ) − M ẍ``. The intention ``x_h`` is unknown, so from voluntary
motion alone ``K`` cannot be separated from ``x_h``. But ``x_h`` is slow (below ~2 Hz). Passing
``x`` and ``f`` through the *same* causal band-pass ``B`` (which commutes with differentiation)
gives ``B f = −K B x − D B ẋ − M B ẍ + (K B x_h + D B ẋ_h)``, and the bracket is negligible once
``B`` rejects the voluntary band. Anything that moves the object above the voluntary band — the
perturbation probe (:mod:`cocarry.impedance.probing`), or a human tremor — then identifies
``K, D, M`` by linear regression. The estimator does not need to know where the probe is: the
default band (3–40 Hz) contains every probe between 3 and 20 Hz.

Per axis the regression ``y = φᵀ θ`` with ``y = −B f``, ``φ = [B x, B ẋ, B ẍ]`` (central
differences of ``B x``, the force delayed by one sample to line up) and ``θ = [K, D, M]`` is solved
by exponentially-weighted recursive least squares. Two banks run side by side: a *slow* one
(memory ``tau`` = 2.5 s: low variance, reported) and a *fast* one (``tau_fast`` = 0.3 s). When the
fast estimate leaves the slow one's confidence region (``threshold`` standard deviations for
``confirm`` seconds) the parameters have changed — the human stiffened — and the slow bank is
restarted from the fast one, so a step change is followed in well under a second while the
steady-state estimate averages over seconds. The covariance is bounded against wind-up when
nothing excites the arm. Standard deviations come from the RLS covariance times the residual
variance, inflated by the correlation time of the band-passed noise.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from .. import DEFAULT_DT
from .._validation import positive
from ..errors import CocarryError
from .base import CausalFilter, ImpedanceEstimate, check_dt, check_xf_step

__all__ = ["OnlineRLS"]


class OnlineRLS:
    """Online per-axis estimate of ``M, D, K`` (see the module docstring).

    Parameters
    ----------
    dt: sample time [s].
    band: ``(f_low, f_high)`` [Hz] of the regression band (default 3–40 Hz).
    highpass_order, lowpass_order: Butterworth orders of the two band edges (default 4, 2).
    tau: memory of the reported (slow) bank [s] (default 2.5 s).
    tau_fast: memory of the change-detecting bank [s] (default 0.3 s); ``None`` disables it.
    threshold, confirm: change detection — normalised distance between the banks [σ] and how
        long it must persist [s] (defaults 3.0 and 0.05 s).
    prior: ``(M, D, K)`` starting estimate (default mid-range 1.5 kg, 30 N·s/m, 600 N/m).
    prior_std: its standard deviation (default 2 kg, 40 N·s/m, 800 N/m): RLS starts from it.
    min_excitation: band-passed position RMS [m] below which no update is made (default 0.1 mm).
    """

    name = "online"

    def __init__(self, dt: float = DEFAULT_DT, band=(3.0, 40.0), highpass_order: int = 4,
                 lowpass_order: int = 2, tau: float = 2.5, tau_fast: float | None = 0.3,
                 threshold: float = 3.0, confirm: float = 0.05, prior=(1.5, 30.0, 600.0),
                 prior_std=(2.0, 40.0, 800.0), min_excitation: float = 1e-4):
        self.dt = check_dt(dt)
        nyq = 0.5 / self.dt
        try:
            lo, hi = (float(b) for b in band)
        except (TypeError, ValueError):
            raise CocarryError(f"band: expected (f_low, f_high) in Hz, got {band!r}") from None
        if not (0 < lo < hi) or not np.isfinite(hi):
            raise CocarryError(f"band: need 0 < f_low < f_high, got {band}")
        hi = min(hi, 0.8 * nyq)
        if lo >= hi:
            raise CocarryError(f"band: f_low {lo} Hz must be below 0.8 × Nyquist ({hi:g} Hz)")
        self.band = (lo, hi)
        self.tau = positive(tau, "tau")
        self.tau_fast = None if tau_fast is None else positive(tau_fast, "tau_fast")
        for name, v in (("tau", self.tau), ("tau_fast", self.tau_fast)):
            if v is not None and v < 5 * self.dt:
                raise CocarryError(f"{name}: {v} s is shorter than five samples")
        if self.tau_fast is not None and self.tau_fast >= self.tau:
            raise CocarryError("tau_fast: must be shorter than tau")
        self.threshold = positive(threshold, "threshold")
        self.confirm = positive(confirm, "confirm", allow_zero=True)
        for name, v in (("highpass_order", highpass_order), ("lowpass_order", lowpass_order)):
            if int(v) != v or not 1 <= v <= 8:
                raise CocarryError(f"{name}: must be an integer 1..8, got {v}")
        hp = signal.butter(int(highpass_order), lo, "highpass", fs=1 / self.dt, output="sos")
        lp = signal.butter(int(lowpass_order), hi, "lowpass", fs=1 / self.dt, output="sos")
        self._sos = np.vstack([hp, lp])
        prior = np.asarray(prior, float)
        prior_std = np.asarray(prior_std, float)
        if prior.shape != (3,) or prior_std.shape != (3,) or not np.all(np.isfinite(prior)) \
                or np.any(prior < 0) or not np.all(prior_std > 0) \
                or not np.all(np.isfinite(prior_std)):
            raise CocarryError("prior/prior_std: expected (M, D, K) >= 0 and std > 0")
        self._prior_theta = prior[::-1].copy()          # internal order K, D, M
        self._prior_std = prior_std[::-1].copy()
        self.min_excitation = positive(min_excitation, "min_excitation", allow_zero=True)
        # column scaling: θ' = θ / s, φ' = φ s with s = [1/w0², 1/w0, 1] (w0 = band centre)
        w0 = 2 * np.pi * np.sqrt(lo * hi)
        self._scale = np.array([1 / w0**2, 1 / w0, 1.0])
        taus = [self.tau] * 3 + ([self.tau_fast] * 3 if self.tau_fast else [])
        self._lam = np.exp(-self.dt / np.array(taus))      # rows: slow x,y,z [, fast x,y,z]
        self._rows = len(taus)
        # variance inflation for correlated residuals: equivalent number of correlated samples
        imp = signal.sosfilt(self._sos, np.r_[1.0, np.zeros(int(2 / self.dt))])
        ac = np.correlate(imp, imp, "full")[len(imp) - 1:]
        ac /= ac[0]
        self._kappa = float(max(1.0, 1 + 2 * np.sum(ac[1:] ** 2)))
        self._confirm_n = max(1, int(round(self.confirm / self.dt)))
        self.reset()

    def reset(self) -> None:
        """Forget everything: back to the prior."""
        self._filt = CausalFilter(self._sos, 6)
        self._h1 = np.zeros(6)          # band-passed [x, f] at k-1
        self._h2 = np.zeros(6)          # ... at k-2
        self._n = 0
        r = self._rows
        self.theta = np.tile(self._prior_theta / self._scale, (r, 1))       # (rows, 3)
        p0 = (self._prior_std / self._scale) ** 2
        self._P0 = np.diag(p0)
        self.P = np.tile(self._P0, (r, 1, 1))
        self._pmax = 10 * p0
        self._s2 = np.zeros(r)           # residual variance (EWMA)
        self._wsum = np.zeros(r)         # EWMA weight accumulated (bias correction of _s2)
        self._exc = np.zeros(3)          # EWMA of (B x)², fast memory
        self._over = np.zeros(3, int)    # consecutive samples the banks disagree
        self.changes = 0                 # detected parameter changes (all axes)
        self._first = True

    def step(self, x, f) -> ImpedanceEstimate:
        """Consume one sample: position ``x`` (3,) [m], force ``f`` (3,) [N] → estimate."""
        x, f = check_xf_step(x, f)
        u = np.concatenate([x, f])
        if self._first:
            self._offset = u.copy()
            self._first = False
        yb = self._filt(u - self._offset)
        h1, h2 = self._h1, self._h2
        self._n += 1
        if self._n >= 3:
            dt = self.dt
            xb0, xb1, xb2 = yb[:3], h1[:3], h2[:3]
            phi = np.stack([xb1, (xb0 - xb2) / (2 * dt), (xb0 - 2 * xb1 + xb2) / dt**2], axis=1)
            phi *= self._scale                     # (3 axes, 3)
            y = -h1[3:]
            if self._rows == 6:
                phi = np.vstack([phi, phi])
                y = np.concatenate([y, y])
            self._update(phi, y, xb1)
        self._h2 = h1
        self._h1 = yb
        return self.estimate()

    def _update(self, phi, y, xb) -> None:
        lam = self._lam
        lf = lam[-1]
        self._exc = lf * self._exc + (1 - lf) * xb**2
        active = np.sqrt(self._exc) >= self.min_excitation
        if self._rows == 6:
            active = np.concatenate([active, active])
        if not active.any():
            return
        P = self.P
        Pphi = np.einsum("aij,aj->ai", P, phi)
        denom = lam + np.einsum("ai,ai->a", phi, Pphi)
        err = y - np.einsum("ai,ai->a", phi, self.theta)
        gain = Pphi / denom[:, None]
        newP = (P - gain[:, :, None] * Pphi[:, None, :]) / lam[:, None, None]
        # bound the covariance (anti-windup) at ten times the prior variance, per parameter
        d = np.einsum("aii->ai", newP)
        shrink = np.sqrt(np.minimum(1.0, self._pmax / np.maximum(d, 1e-300)))
        newP *= shrink[:, :, None] * shrink[:, None, :]
        a = active
        self.theta[a] += gain[a] * err[a, None]
        self.P[a] = newP[a]
        self._s2[a] = lam[a] * self._s2[a] + (1 - lam[a]) * err[a] ** 2 * lam[a] / denom[a]
        self._wsum[a] = lam[a] * self._wsum[a] + (1 - lam[a])
        if self._rows == 6:
            self._detect()

    def _std(self) -> np.ndarray:
        var = np.einsum("aii->ai", self.P) * self._scale**2
        s2 = self._s2 / np.maximum(self._wsum, 1e-12)
        # weighted-LS covariance ≈ σ² P / (1 + λ), × κ for the band-passed noise's correlation
        # time; the prior's variance bounds it while no data has arrived
        std = np.sqrt(var * s2[:, None] * self._kappa / (1 + self._lam[:, None]))
        prior_std = np.sqrt(var)
        return np.where(self._wsum[:, None] > 0.05, std, prior_std)

    def _detect(self) -> None:
        th = self.theta * self._scale
        std = self._std()
        z = np.abs(th[3:] - th[:3]) / np.sqrt(std[3:] ** 2 + std[:3] ** 2 + 1e-30)
        bad = z.max(axis=1) > self.threshold
        # the fast bank is trusted only once its own window has filled
        bad &= self._wsum[3:] > 0.9
        self._over = np.where(bad, self._over + 1, 0)
        for a in np.flatnonzero(self._over >= self._confirm_n):
            # restart the slow bank: fast estimate as its mean, the prior's covariance, so that
            # it is re-learnt by least squares from the data since the change
            self.theta[a] = self.theta[a + 3]
            self.P[a] = self._P0
            self._s2[a] = self._s2[a + 3]
            self._wsum[a] = self._wsum[a + 3]
            self._over[a] = 0
            self.changes += 1

    def estimate(self) -> ImpedanceEstimate:
        """The current (slow-bank) estimate, clipped at zero, with its standard deviations."""
        th = np.maximum(self.theta[:3] * self._scale, 0.0)             # (3, [K, D, M])
        std = self._std()[:3]
        return ImpedanceEstimate(mass=th[:, 2], damping=th[:, 1], stiffness=th[:, 0],
                                 mass_std=std[:, 2], damping_std=std[:, 1],
                                 stiffness_std=std[:, 0])
