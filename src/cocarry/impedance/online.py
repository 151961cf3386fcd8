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
        (see :meth:`_refit_since_change`). ``None`` disables it.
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
        self.residual_ratio = positive(residual_ratio, "residual_ratio")
        self.residual_tau = positive(residual_tau, "residual_tau")
        self._lr = float(np.exp(-self.dt / self.residual_tau))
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
        # column scaling: θ' = θ / s, φ' = φ s with s = [w0², w0, 1] (w0 = band centre), so
        # that for motion at w0 the three regressors (x w0², ẋ w0, ẍ) are of one size
        w0 = 2 * np.pi * np.sqrt(lo * hi)
        self._scale = np.array([w0**2, w0, 1.0])
        taus = [self.tau] * 3 + ([self.tau_fast] * 3 if self.tau_fast else [])
        self._lam = np.exp(-self.dt / np.array(taus))      # rows: slow x,y,z [, fast x,y,z]
        self._rows = len(taus)
        # variance inflation for correlated residuals: equivalent number of correlated samples
        imp = signal.sosfilt(self._sos, np.r_[1.0, np.zeros(int(2 / self.dt))])
        ac = np.correlate(imp, imp, "full")[len(imp) - 1:]
        ac /= ac[0]
        self._kappa = float(max(1.0, 1 + 2 * np.sum(ac[1:] ** 2)))
        self._confirm_n = max(1, int(round(self.confirm / self.dt)))
        self._didx = np.arange(3)
        self._wl_min = 1 - np.exp(-1.0 / self.tau)
        self.carry_mass = bool(carry_mass)
        if changepoint_window is None:
            self._nbuf = 0
        else:
            changepoint_window = positive(changepoint_window, "changepoint_window")
            self._blk = max(1, int(round(positive(block, "block") / self.dt)))
            self._nbuf = int(round(changepoint_window / self.dt))
            if self._nbuf < 8 * self._blk:
                raise CocarryError("changepoint_window: must hold at least eight blocks")
            # zero-input responses of the band-pass from each unit state: after a parameter
            # change at τ, the band-passed force differs from θ₂ᵀφ exactly by a combination of
            # these (the filter's memory of the data before τ)
            # (the low-pass sections' modes die out within ~10 ms: only the high-pass ones)
            ns = len(self._sos)
            psi = []
            for i in range(len(hp)):
                for r in range(2):
                    zi = np.zeros((ns, 2))
                    zi[i, r] = 1.0
                    psi.append(signal.sosfilt(self._sos, np.zeros(self._nbuf + 8), zi=zi)[0])
            psi = np.array(psi).T
            self._psi = psi / np.maximum(np.abs(psi).max(axis=0), 1e-300)
        self.reset()

    def reset(self) -> None:
        """Forget everything: back to the prior."""
        self._filt = CausalFilter(self._sos, 6)
        self._hist = np.zeros((5, 6))   # band-passed [x, f] at k, k-1, ..., k-4 (row 0 = k)
        self._n = 0
        r = self._rows
        self.theta = np.tile(self._prior_theta / self._scale, (r, 1))       # (rows, 3)
        p0 = (self._prior_std / self._scale) ** 2
        self._P0 = np.diag(p0)
        self._P0i = np.diag(1.0 / p0)
        self.P = np.tile(self._P0, (r, 1, 1))
        self._pmax = 10 * p0
        self._s2 = np.zeros(r)           # residual variance (EWMA)
        self._wsum = np.zeros(r)         # EWMA weight accumulated (bias correction of _s2)
        self._exc = np.zeros(3)          # EWMA of (B x)², fast memory
        self._over = np.zeros(3, int)    # consecutive samples the banks disagree
        self._e2s = np.zeros(3)          # slow bank's squared a-priori error, short EWMA
        self._ws = np.zeros(3)
        self._e2l = np.zeros(3)          # ... long EWMA
        self._wl = np.zeros(3)
        self.changes = 0                 # detected parameter changes (all axes)
        self._stdc = None                # std cache (invalidated by every update)
        self._std_last = None            # std reported by estimate() (refreshed every 10 ms)
        self._std_age = 0
        self._std_every = max(1, int(round(0.01 / self.dt)))
        self._first = True
        self.last_change_delay = None    # s from the estimated change time to its detection
        if self._nbuf:
            nb = self._nbuf
            self._bphi = np.zeros((nb, 3, 3))    # slow bank's regressors, ring buffer
            self._by = np.zeros((nb, 3))
            self._bact = np.zeros((nb, 3), bool)
            self._bi = 0
            self._bfill = 0
            self._trc = np.zeros((3, self._psi.shape[1]))   # fitted transient coefficients
            self._trk = np.full(3, -1)                       # samples since the change, -1 off

    def step(self, x, f) -> ImpedanceEstimate:
        """Consume one sample: position ``x`` (3,) [m], force ``f`` (3,) [N] → estimate."""
        x, f = check_xf_step(x, f)
        u = np.concatenate([x, f])
        if self._first:
            self._offset = u.copy()
            self._first = False
        yb = self._filt(u - self._offset)
        h = self._hist
        h[1:] = h[:-1]
        h[0] = yb
        self._n += 1
        if self._n >= 5:
            # five-point central differences at k−2 (error O((ω dt)⁴): the three-point ones
            # under-estimate the acceleration by (ω dt)²/12, which at 15-20 Hz for a 2.5 kg arm
            # is a stiffness error of ~90 N/m); the force is delayed by two samples to match
            dt = self.dt
            xm = h[:, :3]
            xc = xm[2]
            v = (-xm[0] + 8 * xm[1] - 8 * xm[3] + xm[4]) / (12 * dt)
            a = (-xm[0] + 16 * xm[1] - 30 * xc + 16 * xm[3] - xm[4]) / (12 * dt**2)
            phi = np.stack([xc, v, a], axis=1) * self._scale     # (3 axes, 3)
            y = -h[2, 3:]
            if self._nbuf and np.any(self._trk >= 0):
                # remove the fitted filter transient of the last change from the slow bank's
                # force while it lasts (see _refit_since_change)
                y = y.copy()
                on = self._trk >= 0
                k = self._trk[on]
                y[on] -= np.einsum("ai,ai->a", self._psi[k], self._trc[on])
                self._trk[on] += 1
                self._trk[self._trk >= len(self._psi)] = -1
                yf = -h[2, 3:]
            else:
                yf = y
            if self._rows == 6:
                phi = np.vstack([phi, phi])
                y = np.concatenate([y, yf])
            self._update(phi, y, xc)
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
        newP = 0.5 * (newP + newP.transpose(0, 2, 1))
        # bound the covariance (anti-windup) at ten times the prior variance, per parameter;
        # a diagonal that rounding made non-positive is reset to a tiny positive value
        d = np.einsum("aii->ai", newP)
        d = np.where(d > 0, d, 1e-12 * self._pmax)
        shrink = np.sqrt(np.minimum(1.0, self._pmax / d))
        newP *= shrink[:, :, None] * shrink[:, None, :]
        newP[:, self._didx, self._didx] = np.minimum(d, self._pmax)
        self._stdc = None
        if self._nbuf:
            i = self._bi
            self._bphi[i] = phi[:3]
            self._by[i] = y[:3]
            self._bact[i] = active[:3]
            self._bi = (i + 1) % self._nbuf
            self._bfill = min(self._bfill + 1, self._nbuf)
        if active.all():      # the usual case: no masking (same arithmetic, less overhead)
            self.theta += gain * err[:, None]
            self.P = newP
            self._s2 = lam * self._s2 + (1 - lam) * err**2 * lam / denom
            self._wsum = lam * self._wsum + (1 - lam)
            a3 = slice(None)
            e2 = err[:3] ** 2
        else:
            a = active
            lam_a = lam[a]
            self.theta[a] += gain[a] * err[a, None]
            self.P[a] = newP[a]
            self._s2[a] = lam_a * self._s2[a] + (1 - lam_a) * err[a] ** 2 * lam_a / denom[a]
            self._wsum[a] = lam_a * self._wsum[a] + (1 - lam_a)
            a3 = a[:3]
            e2 = err[:3][a3] ** 2
        if self._rows == 6:
            lr, ll = self._lr, lam[0]
            self._e2s[a3] = lr * self._e2s[a3] + (1 - lr) * e2
            self._ws[a3] = lr * self._ws[a3] + (1 - lr)
            self._e2l[a3] = ll * self._e2l[a3] + (1 - ll) * e2
            self._wl[a3] = ll * self._wl[a3] + (1 - ll)
            self._detect()

    def _std(self) -> np.ndarray:
        if self._stdc is not None:
            return self._stdc
        var = np.maximum(np.einsum("aii->ai", self.P), 0.0) * self._scale**2
        s2 = self._s2 / np.maximum(self._wsum, 1e-12)
        # weighted-LS covariance ≈ σ² P / (1 + λ), × κ for the band-passed noise's correlation
        # time. RLS carries the prior in σ²-normalised units (P⁻¹ = P0⁻¹ + Σφφᵀ), so σ² P
        # would shrink the prior too: in a direction the data never excite (one sine cannot
        # separate K from M) the std would be far too small. The data's information
        # I = P⁻¹ − P0⁻¹ (clipped at 0) is therefore combined with the prior in absolute units,
        # C = (I/σ̃² + P0⁻¹)⁻¹ with σ̃² = σ² κ/(1 + λ): the same as σ̃² P where the data dominate,
        # the prior's variance where they are silent.
        # (Only for the reported slow bank; the fast bank's std, used by the non-default
        # marginal change test, keeps σ̃² P.)
        s2k = np.maximum(s2 * self._kappa / (1 + self._lam), 1e-300)
        std = np.sqrt(var * s2k[:, None])
        try:
            info = np.linalg.inv(self.P[:3]) - self._P0i
            w, V = np.linalg.eigh(0.5 * (info + info.transpose(0, 2, 1)))
            info = np.einsum("aij,aj,akj->aik", V, np.maximum(w, 0.0), V)
            C = np.linalg.inv(info / s2k[:3, None, None] + self._P0i)
            std[:3] = np.sqrt(np.maximum(np.einsum("aii->ai", C), 0.0)) * self._scale
        except np.linalg.LinAlgError:
            pass
        prior_std = np.sqrt(var)
        self._stdc = np.where(self._wsum[:, None] > 0.05, std, prior_std)
        return self._stdc

    def _detect(self) -> None:
        if self.test == "mahalanobis":
            # d² = Δθᵀ (C_fast + C_slow)⁻¹ Δθ in scaled coordinates, C = P σ² κ / (1 + λ): the
            # whole vector, so a change hidden in the K–M correlation of one bank still counts
            d = self.theta[3:] - self.theta[:3]
            s2 = self._s2 / np.maximum(self._wsum, 1e-12) * self._kappa / (1 + self._lam)
            C = self.P[3:] * s2[3:, None, None] + self.P[:3] * s2[:3, None, None]
            try:
                d2 = np.einsum("ai,ai->a", d, np.linalg.solve(C, d[:, :, None])[:, :, 0])
            except np.linalg.LinAlgError:
                d2 = np.zeros(3)
            bad = d2 > self.threshold**2
        else:
            th = self.theta * self._scale
            std = self._std()
            z = np.abs(th[3:] - th[:3]) / np.sqrt(std[3:] ** 2 + std[:3] ** 2 + 1e-30)
            bad = z.max(axis=1) > self.threshold
        # the fast bank is trusted only once its own window has filled
        bad &= self._wsum[3:] > 0.9
        # residual test, once the long-run residual has about a second of data
        ratio = (self._e2s / np.maximum(self._ws, 1e-12)) / np.maximum(
            self._e2l / np.maximum(self._wl, 1e-12), 1e-30)
        bad |= (ratio > self.residual_ratio) & (self._wl > self._wl_min)
        self._over = np.where(bad, self._over + 1, 0)
        for a in np.flatnonzero(self._over >= self._confirm_n):
            refit = self.restart == "prior" and self._nbuf and self._refit_since_change(a)
            if refit:
                pass
            elif self.restart == "prior":
                # restart the slow bank: fast estimate as its mean, the prior's covariance, so
                # that it is re-learnt by least squares from the data since the change
                self.theta[a] = self.theta[a + 3]
                self.P[a] = self._P0
            else:
                # inflate the slow bank's covariance along the change (θ_fast − θ_slow) only:
                # what it knows in other directions is kept, which matters when the probe
                # excites one frequency at a time (chirp) and the fast bank is ill-conditioned
                d = self.theta[a + 3] - self.theta[a]
                self.P[a] = self.P[a] + self.inflation * np.outer(d, d)
            if not refit:
                self._s2[a] = self._s2[a + 3]
                self._wsum[a] = self._wsum[a + 3]
            self._e2l[a], self._wl[a] = self._e2s[a], self._ws[a]
            self._over[a] = 0
            self.changes += 1
            self._stdc = None
            self._std_last = None

    def _refit_since_change(self, a: int) -> bool:
        """Slow bank of axis ``a`` ← least squares on the data since the estimated change.

        With ``f = θ(t)ᵀu`` and θ stepping from θ₁ to θ₂ at τ, linearity of the band-pass ``B``
        gives, for t ≥ τ, ``B f = θ₂ᵀ B u + ψ(t − τ) c`` exactly, where the columns of ψ are the
        filter's zero-input responses (its memory of the data before τ; they last ~0.3 s for the
        3 Hz high-pass) and ``c`` is unknown. Ignoring that transient biases a fit on the first
        second after a step by ~10 % (measured on soft arms); fitting ``c`` as a nuisance
        parameter removes the bias. The change time τ is the block boundary of the buffered
        data minimising the total squared error of a fit before it (θ only) plus a fit after it
        (θ and c) — the maximum-likelihood change point for Gaussian errors. The slow bank then
        gets the post-τ fit (forgetting-weighted, regularised by the prior covariance around
        the fast estimate), the marginal covariance of θ, and its residual variance; the fitted
        transient is subtracted from its next force samples. Returns False if too little data.
        """
        n = self._bfill
        blk = self._blk
        if n < 6 * blk:
            return False
        idx = (self._bi - n + np.arange(n)) % self._nbuf          # oldest → newest
        act = self._bact[idx, a][:, None]
        Phi = self._bphi[idx, a] * act
        Y = self._by[idx, a] * act[:, 0]
        cA = np.cumsum(Phi[:, :, None] * Phi[:, None, :], axis=0)
        cb = np.cumsum(Phi * Y[:, None], axis=0)
        cc = np.cumsum(Y**2)
        ridge = 1e-9 * np.trace(cA[-1]) * np.eye(3) + 1e-300 * np.eye(3)
        npsi = self._psi.shape[1]
        best, k_best = np.inf, None
        for k in range(2 * blk, n - 2 * blk + 1, blk):       # τ = buffer index k
            try:
                th = np.linalg.solve(cA[k - 1] + ridge, cb[k - 1])
            except np.linalg.LinAlgError:
                continue
            pre = cc[k - 1] - cb[k - 1] @ th
            try:
                th2 = np.linalg.solve(cA[-1] - cA[k - 1] + ridge, cb[-1] - cb[k - 1])
            except np.linalg.LinAlgError:
                continue
            post = (cc[-1] - cc[k - 1]) - (cb[-1] - cb[k - 1]) @ th2
            if pre + post < best:
                best, k_best = pre + post, k
        if k_best is None:
            return False
        m = n - k_best
        R = np.column_stack([Phi[k_best:], self._psi[:m]])
        w = np.exp(-np.arange(m)[::-1] * self.dt / self.tau)       # slow bank's forgetting
        G = R.T @ (R * w[:, None])
        rhs = R.T @ (w * Y[k_best:])
        # prior of the refit: the fast bank's K and D with the prior's (wide) variance, but the
        # mass carried over from before the change with the slow bank's own variance — the
        # limb's mass does not change when the human co-contracts (K, D are neural), and for
        # a soft, heavy arm the K–M correlation of a short window is what limits K
        th0 = self.theta[a + 3].copy()
        p0 = np.diag(self._P0).copy()
        if self.carry_mass:
            th0[2] = self.theta[a, 2]
            p0[2] = min(p0[2], 4.0 * self.P[a, 2, 2])
        P0i = np.diag(1.0 / p0)
        G[:3, :3] += P0i
        rhs[:3] += P0i @ th0
        G[3:, 3:] += 1e-9 * np.trace(G[3:, 3:]) * np.eye(npsi) / npsi + 1e-300 * np.eye(npsi)
        try:
            Ginv = np.linalg.inv(G)
        except np.linalg.LinAlgError:
            return False
        sol = Ginv @ rhs
        res = Y[k_best:] - R @ sol
        P = 0.5 * (Ginv[:3, :3] + Ginv[:3, :3].T)
        self.theta[a] = sol[:3]
        self.P[a] = P
        lam = self._lam[a]
        wsum = 1 - lam ** float(act[k_best:].sum())
        self._s2[a] = float(np.sum(w * res**2) / max(np.sum(w), 1.0)) * wsum
        self._wsum[a] = wsum
        self._trc[a] = sol[3:]
        self._trk[a] = -1
        self.last_change_delay = m * self.dt
        return True

    def raw(self) -> tuple[np.ndarray, np.ndarray]:
        """Unclipped slow-bank estimate and std, each ``(3 axes, [M, D, K])`` — a clearly
        negative value means the force is not an arm's reaction to the motion (no probe, or the
        motion is caused by the force, e.g. a free-drive robot)."""
        th = self.theta[:3] * self._scale
        return th[:, ::-1].copy(), self._std()[:3, ::-1].copy()

    def excited(self) -> np.ndarray:
        """Per axis: has there been motion in the estimation band (above ``min_excitation``)?"""
        return self._wsum[:3] > 0.05

    def _theta_now(self) -> np.ndarray:
        return self.theta[:3] * self._scale

    def estimate(self, fresh: bool = False) -> ImpedanceEstimate:
        """The current (slow-bank) estimate, clipped at zero, with its standard deviations
        (refreshed every 10 ms on the per-sample path; ``fresh=True`` recomputes them now)."""
        if fresh:
            self._std_last = None
        th = np.maximum(self._theta_now(), 0.0)                          # (3, [K, D, M])
        # the std costs about half a step: on the per-sample path it is refreshed every
        # 10 ms (and at once after a detected change); raw() always gives the current one
        if self._std_last is None or self._std_age >= self._std_every:
            self._std_last = self._std()[:3].copy()
            self._std_age = 0
        self._std_age += 1
        std = self._std_last
        return ImpedanceEstimate(mass=th[:, 2], damping=th[:, 1], stiffness=th[:, 0],
                                 mass_std=std[:, 2], damping_std=std[:, 1],
                                 stiffness_std=std[:, 0])
