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

Per axis the regression ``y = φᵀ θ`` with ``y = −B f``, ``φ = [B x, B ẋ, B ẍ]`` (five-point
central differences of ``B x``, the force delayed by two samples to line up) and
``θ = [K, D, M]`` is solved
by exponentially-weighted recursive least squares. Two banks run side by side: a *slow* one
(memory ``tau`` = 2.5 s: low variance, reported) and a *fast* one (``tau_fast`` = 0.3 s). When the
fast estimate leaves the slow one's confidence region (Mahalanobis distance above ``threshold``
for ``confirm`` seconds) or the slow bank's recent prediction error jumps, the parameters have
changed — the human stiffened — and the slow bank is
restarted from the fast one, so a step change is followed in well under a second while the
steady-state estimate averages over seconds. The covariance is bounded against wind-up when
nothing excites the arm. Standard deviations come from the RLS covariance times the residual
variance, inflated by the correlation time of the band-passed noise.

The computation is :mod:`cocarry.core.est_online` (compiled); this class validates the settings,
designs the band-pass and its zero-input responses, owns the core arrays and reads them.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from .. import DEFAULT_DT
from .._validation import positive
from ..core import est_online as core
from ..errors import CocarryError
from .base import ImpedanceEstimate, OnlineEstimator, estimate_from_out

__all__ = ["OnlineRLS"]


class OnlineRLS(OnlineEstimator):
    """Online per-axis estimate of ``M, D, K`` (see the module docstring).

    Parameters
    ----------
    dt: sample time [s].
    band: ``(f_low, f_high)`` [Hz] of the regression band (default 3–40 Hz).
    highpass_order, lowpass_order: Butterworth orders of the two band edges (default 4, 2).
    tau: memory of the reported (slow) bank [s] (default 2.5 s).
    tau_fast: memory of the change-detecting bank [s] (default 0.3 s); ``None`` disables it.
    threshold, confirm, test: change detection — distance between the banks' estimates in
        standard deviations and how long it must persist (defaults 3.5 σ and 0.05 s);
        ``test='mahalanobis'`` (default) measures it on the whole (K, D, M) vector with the
        banks' full covariances, ``'marginal'`` per parameter (blind to a change that hides in
        the K–M correlation of a single-frequency window, e.g. for a soft, heavy arm).
    residual_ratio, residual_tau: second change test — the slow bank's mean squared prediction
        error over the last ``residual_tau`` s (default 0.2 s) exceeds ``residual_ratio``
        (default 2.5) times its long-run value. More sensitive than the parameter test when the
        stiffness is small compared with the inertial force of the probe.
    restart, inflation: what a detected change does to the slow bank: ``'prior'`` (default)
        restarts it from the fast estimate with the prior covariance; ``'inflate'`` adds
        ``inflation`` × (θ_fast − θ_slow)(θ_fast − θ_slow)ᵀ to its covariance (keeps what it
        knows in other directions, but follows a step more slowly).
    changepoint_window, block: on a detected change the slow bank is refitted on the data since
        the *estimated* change time instead of restarting at the detection (which loses the
        detection delay, 0.1–0.4 s for soft arms): the change time is the maximum-likelihood
        split of the last ``changepoint_window`` seconds (default 2 s) at ``block``-second
        resolution (default 25 ms), and the refit includes the band-pass filter's transient
        (see :func:`cocarry.core.est_online._refit`). ``None`` disables it.
    carry_mass: in that refit, keep the mass estimate from before the change as a prior (with
        four times its variance): the limb's mass does not change when the human stiffens
        (default True).
    prior: ``(M, D, K)`` starting estimate (default mid-range 1.5 kg, 30 N·s/m, 600 N/m).
    prior_std: its standard deviation (default 2 kg, 40 N·s/m, 800 N/m): RLS starts from it.
    min_excitation: band-passed position RMS [m] below which no update is made (default 0.1 mm).
    """

    name = "online"

    def __init__(self, dt: float = DEFAULT_DT, band=(3.0, 40.0), highpass_order: int = 4,
                 lowpass_order: int = 2, tau: float = 2.5, tau_fast: float | None = 0.3,
                 threshold: float = 3.5, confirm: float = 0.05, residual_ratio: float = 2.5,
                 residual_tau: float = 0.2, restart: str = "prior", inflation: float = 4.0,
                 test: str = "mahalanobis", changepoint_window: float | None = 2.0,
                 block: float = 0.025, carry_mass: bool = True,
                 prior=(1.5, 30.0, 600.0),
                 prior_std=(2.0, 40.0, 800.0), min_excitation: float = 1e-4):
        super().__init__(dt)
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
        self.residual_ratio = positive(residual_ratio, "residual_ratio")
        self.residual_tau = positive(residual_tau, "residual_tau")
        if restart not in ("inflate", "prior"):
            raise CocarryError(f"restart: expected 'inflate' or 'prior', got {restart!r}")
        self.restart = restart
        if test not in ("marginal", "mahalanobis"):
            raise CocarryError(f"test: expected 'marginal' or 'mahalanobis', got {test!r}")
        self.test = test
        self.inflation = positive(inflation, "inflation")
        for name, v in (("highpass_order", highpass_order), ("lowpass_order", lowpass_order)):
            if int(v) != v or not 1 <= v <= 8:
                raise CocarryError(f"{name}: must be an integer 1..8, got {v}")
        hp = signal.butter(int(highpass_order), lo, "highpass", fs=1 / self.dt, output="sos")
        lp = signal.butter(int(lowpass_order), hi, "lowpass", fs=1 / self.dt, output="sos")
        sos = np.vstack([hp, lp])
        try:
            prior = np.asarray(prior, float)
            prior_std = np.asarray(prior_std, float)
        except (TypeError, ValueError):
            raise CocarryError("prior/prior_std: expected (M, D, K) numbers") from None
        if prior.shape != (3,) or prior_std.shape != (3,) or not np.all(np.isfinite(prior)) \
                or np.any(prior < 0) or not np.all(prior_std > 0) \
                or not np.all(np.isfinite(prior_std)):
            raise CocarryError("prior/prior_std: expected (M, D, K) >= 0 and std > 0")
        self.prior, self.prior_std = prior.copy(), prior_std.copy()
        self.min_excitation = positive(min_excitation, "min_excitation", allow_zero=True)
        self.carry_mass = bool(carry_mass)
        # column scaling: θ' = θ / s, φ' = φ s with s = [w0², w0, 1] (w0 = band centre), so
        # that for motion at w0 the three regressors (x w0², ẋ w0, ẍ) are of one size
        w0 = 2 * np.pi * np.sqrt(lo * hi)
        scale = np.array([w0**2, w0, 1.0])
        taus = [self.tau] * 3 + [self.tau_fast or self.tau] * 3
        lam = np.exp(-self.dt / np.array(taus))      # rows: slow x, y, z, fast x, y, z
        # variance inflation for correlated residuals: equivalent number of correlated samples
        imp = signal.sosfilt(sos, np.r_[1.0, np.zeros(int(2 / self.dt))])
        ac = np.correlate(imp, imp, "full")[len(imp) - 1:]
        ac /= ac[0]
        kappa = float(max(1.0, 1 + 2 * np.sum(ac[1:] ** 2)))
        if changepoint_window is None:
            nbuf, blk = 0, 1
            psi = np.zeros((0, 0))
        else:
            changepoint_window = positive(changepoint_window, "changepoint_window")
            blk = max(1, int(round(positive(block, "block") / self.dt)))
            nbuf = int(round(changepoint_window / self.dt))
            if nbuf < 8 * blk:
                raise CocarryError("changepoint_window: must hold at least eight blocks")
            psi = self._zero_input_responses(sos, len(hp), nbuf + 8)
        self.changepoint_window = changepoint_window
        self._build("online", core.ONLINE_PARAMS, core.ONLINE_STATE,
                    rows=6 if self.tau_fast else 3, lam=lam, scale=scale,
                    theta0=prior[::-1] / scale, p0=(prior_std[::-1] / scale) ** 2, kappa=kappa,
                    min_excitation=self.min_excitation, threshold=self.threshold,
                    confirm_n=max(1, int(round(self.confirm / self.dt))),
                    residual_ratio=self.residual_ratio, lr=float(np.exp(-self.dt /
                                                                        self.residual_tau)),
                    wl_min=1 - np.exp(-1.0 / self.tau), marginal=float(test == "marginal"),
                    inflate=float(restart == "inflate"), inflation=self.inflation,
                    carry_mass=float(self.carry_mass), nbuf=nbuf, blk=blk,
                    std_every=max(1, int(round(0.01 / self.dt))), sos=sos.shape,
                    psi=psi.shape, decay=(nbuf,), z=(len(sos), 2, 6), bphi=(nbuf, 3, 3),
                    by=(nbuf, 3), bact=(nbuf, 3))
        P = core.ONLINE_PARAMS
        P.view(self._p, "sos")[...] = sos
        P.view(self._p, "psi")[...] = psi
        P.view(self._p, "decay")[...] = np.exp(-np.arange(nbuf) * self.dt / self.tau)
        self._scale = scale
        self.reset()

    @staticmethod
    def _zero_input_responses(sos, n_highpass: int, n: int) -> np.ndarray:
        """``(n, 2 n_highpass)``: the band-pass's response to no input from each unit state of
        its high-pass sections, each column scaled to a peak of 1. After a parameter change at
        τ the band-passed force differs from θ₂ᵀφ exactly by a combination of these (the
        filter's memory of the data before τ); the low-pass sections' modes die out within
        ~10 ms and are left out."""
        ns = len(sos)
        psi = []
        for i in range(n_highpass):
            for r in range(2):
                zi = np.zeros((ns, 2))
                zi[i, r] = 1.0
                psi.append(signal.sosfilt(sos, np.zeros(n), zi=zi)[0])
        psi = np.array(psi).T
        return psi / np.maximum(np.abs(psi).max(axis=0), 1e-300)

    # ------------------------------------------------------------------ the core state
    def _field(self, name: str) -> np.ndarray:
        return core.ONLINE_STATE.view(self._s, name)

    @property
    def theta(self) -> np.ndarray:
        """``(rows, 3)`` view: the banks' scaled ``[K, D, M] / scale`` (rows slow x, y, z
        [, fast x, y, z])."""
        rows = int(core.ONLINE_PARAMS.get(self._p, "rows"))
        return self._field("theta").reshape(6, 3)[:rows]

    @property
    def P(self) -> np.ndarray:
        """``(rows, 3, 3)`` view: the banks' RLS covariances (scaled units)."""
        rows = int(core.ONLINE_PARAMS.get(self._p, "rows"))
        return self._field("P").reshape(6, 3, 3)[:rows]

    @property
    def changes(self) -> int:
        """Detected parameter changes (all axes) since the last reset."""
        return int(core.ONLINE_STATE.get(self._s, "changes"))

    @property
    def last_change_delay(self) -> float | None:
        """Seconds from the estimated change time to its detection, of the last refit (``None``
        before one)."""
        d = core.ONLINE_STATE.get(self._s, "delay")
        return None if np.isnan(d) else d

    def _std(self) -> np.ndarray:
        core.online_std(self._p, self._s)
        rows = int(core.ONLINE_PARAMS.get(self._p, "rows"))
        return self._field("std").reshape(6, 3)[:rows].copy()

    def raw(self) -> tuple[np.ndarray, np.ndarray]:
        """Unclipped slow-bank estimate and std, each ``(3 axes, [M, D, K])`` — a clearly
        negative value means the force is not an arm's reaction to the motion (no probe, or the
        motion is caused by the force, e.g. a free-drive robot)."""
        th = self.theta[:3] * self._scale
        return th[:, ::-1].copy(), self._std()[:3, ::-1].copy()

    def excited(self) -> np.ndarray:
        """Per axis: has there been motion in the estimation band (above ``min_excitation``)?"""
        return self._field("wsum")[:3] > 0.05

    def estimate(self, fresh: bool = False) -> ImpedanceEstimate:
        """The current (slow-bank) estimate, clipped at zero, with its standard deviations
        (refreshed every 10 ms on the per-sample path; ``fresh=True`` recomputes them now)."""
        core.online_estimate(self._p, self._s, self._out, bool(fresh))
        return estimate_from_out(self._out)
