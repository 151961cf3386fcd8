"""IEFD: impedance estimation in the frequency domain (Fu et al.; thesis Algorithm 2).

Spectral estimates match MATLAB's defaults: :func:`tfestimate` (H1 = P_yx / P_xx) and
:func:`mscohere` use a *symmetric* Hamming window of length ``⌊N/4.5⌋`` (eight segments, 50 %
overlap), ``nfft = max(256, 2^nextpow2(L))`` and no detrending — scipy's defaults differ (Hann,
256 samples, constant detrend), so every argument is passed explicitly.

Two fits:

``cost='thesis'`` — the thesis' version: ``H = X/F`` from ``tfestimate(f, x)``, the absolute
    complex error of eq. 3.30 weighted by coherence over *all* bins, a bounded SLSQP fit (the
    stand-in for ``fmincon``) from a start guess. Kept to reproduce Tables 3.6–3.7 and to show
    why it fails (``docs/impedance.md``).
``cost='relative'`` (default) — what works: the arm's impedance ``Z = −F/X`` from
    ``tfestimate(x, −f)`` (the H1 estimator is unbiased for noise on its *output*, and the sensor
    noise is on the force), only bins above the voluntary band (``f_min`` = 2.5 Hz, where the
    intention has no power) weighted by ``γ²/(1−γ²)`` (inverse variance of the estimate) and
    relative to ``|Z|``; the three-parameter model ``Z = M s² + D s + K`` (eq. 3.33) is linear in
    its parameters, so the bounded fit is an exact bounded linear least-squares problem
    (``scipy.optimize.lsq_linear``), refined once with model-based weights. The five-parameter
    model (eq. 3.29) is fitted with bounded nonlinear least squares (``least_squares``) from the
    three-parameter solution. The transfer function uses one Hamming window over the whole
    record (``segments=1``) instead of MATLAB's eight segments: with eight, the main lobe of the
    short window mixes neighbouring probe tones and the bins just outside the probe band carry
    the edge tone's impedance at the wrong frequency, biasing mass and stiffness low (measured in
    ``docs/impedance.md``); the coherence weights still use eight segments, where two unrelated
    signals almost never look coherent.

No band needs to be given: the coherence weights select the bins where the robot's motion (a
probe) excites the arm, wherever that is between ``f_min`` and ``f_max``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal

from .. import DEFAULT_DT
from .._validation import as_samples, positive
from ..errors import CocarryError
from .base import ImpedanceEstimate, ImpedanceTrack, OnlineEstimator, check_xf

__all__ = ["IEFDFit", "IEFDWindowed", "iefd", "mscohere", "spectral_args", "tfestimate",
           "time_domain_fit", "validate"]

BOUNDS3 = {"mass": (0.0, 20.0), "damping": (0.0, 500.0), "stiffness": (0.0, 20000.0)}
"""Bounds of the three-parameter fit (kg, N·s/m, N/m)."""


def spectral_args(n: int, segments: int = 8) -> dict:
    """MATLAB's default ``tfestimate``/``mscohere`` segmentation for ``n`` samples (eight
    segments with 50 % overlap: ``L = ⌊n/4.5⌋``; other ``segments`` give ``⌊2n/(segments+1)⌋``)."""
    if n < 16:
        raise CocarryError(f"too few samples for a spectral estimate: {n} < 16")
    L = int(np.floor(2 * n / (segments + 1)))
    nfft = max(256, int(2 ** np.ceil(np.log2(L))))
    return {"window": signal.windows.hamming(L, sym=True), "nperseg": L, "noverlap": L // 2,
            "nfft": nfft, "detrend": False}


def tfestimate(u, y, fs: float, segments: int = 8):
    """Welch H1 transfer-function estimate from input ``u`` to output ``y`` (1-D each), MATLAB
    defaults (see module docstring). Returns ``(freqs, H)``."""
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    kw = spectral_args(len(u), segments)
    freqs, puu = signal.welch(u, fs=fs, **kw)
    _, puy = signal.csd(u, y, fs=fs, **kw)          # scipy: conj(U) Y
    with np.errstate(divide="ignore", invalid="ignore"):
        return freqs, puy / puu


def mscohere(u, y, fs: float, segments: int = 8):
    """Magnitude-squared coherence with MATLAB's defaults. Returns ``(freqs, γ²)``."""
    kw = spectral_args(len(u), segments)
    f, c = signal.coherence(np.asarray(u, float), np.asarray(y, float), fs=fs, **kw)
    return f, np.nan_to_num(c)


def h_arm5(s, M, b1, k1, b2, k2):
    """Eq. 3.29: hand admittance ``X/F`` of the arm + grip model."""
    num = M * s**2 + (b1 + b2) * s + k1 + k2
    den = b1 * M * s**3 + (b1 * b2 + k1 * M) * s**2 + (b2 * k1 + b1 * k2) * s + k1 * k2
    return num / den


@dataclass
class IEFDFit:
    """Result of one IEFD fit on one axis."""

    mass: float
    damping: float
    stiffness: float
    model: str = "3"
    params5: dict | None = None        # M, b1, k1, b2, k2 of the five-parameter model
    # (for model '5', mass/damping/stiffness are the arm's M, b2, k2; the grip is in params5)
    n_bins: int = 0                    # bins that carried weight
    coherence: float = 0.0             # weighted mean coherence of those bins
    freqs: np.ndarray = field(default=None, repr=False)
    response: np.ndarray = field(default=None, repr=False)   # Z (relative) or H (thesis)
    coh: np.ndarray = field(default=None, repr=False)
    info: dict = field(default_factory=dict)   # optimiser diagnostics (thesis fit)
    std: np.ndarray | None = None      # (M, D, K) standard deviations (relative fit, model '3')

    @property
    def ok(self) -> bool:
        return np.isfinite(self.stiffness)


def _nan_fit(model, freqs=None, resp=None, coh=None):
    return IEFDFit(np.nan, np.nan, np.nan, model=model, freqs=freqs, response=resp, coh=coh)


def fit_axis(x, f, fs: float, *, model: str = "3", cost: str = "relative", f_min: float = 2.5,
             f_max: float = 40.0, min_coherence: float = 0.5, segments: int = 1,
             sign: str = "human", x0=None) -> IEFDFit:
    """Fit one axis: position ``x`` [m] and force ``f`` [N] (1-D, same length).

    ``sign='human'``: ``f`` is the force the human applies to the object, so the arm's
    impedance is ``Z = −F/X``; ``sign='applied'``: ``f`` is applied *to* the moving mass (the
    thesis' synthetic ``F = m a``), ``Z = F/X``. ``f_min = 0`` uses every bin (after a linear
    detrend instead of the high-pass) — for the thesis' data, which has no probe.
    """
    if sign not in ("human", "applied"):
        raise CocarryError(f"sign: expected 'human' or 'applied', got {sign!r}")
    if model not in ("3", "5"):
        raise CocarryError(f"model: expected '3' or '5', got {model!r}")
    if cost not in ("relative", "thesis"):
        raise CocarryError(f"cost: expected 'relative' or 'thesis', got {cost!r}")
    if cost == "thesis":
        return _fit_thesis(x, f, fs, model, x0)
    # The same zero-phase high-pass on input and output leaves Z = −F/X unchanged but removes
    # the voluntary motion and the offsets, whose leakage through the Hamming side lobes
    # (−43 dB of a 0.3 m reach ≈ 2 mm) would otherwise swamp a millimetre probe.
    if f_min > 0:
        sos = signal.butter(4, 0.8 * f_min, "highpass", fs=fs, output="sos")
        xb = signal.sosfiltfilt(sos, np.asarray(x, float))
        fb = signal.sosfiltfilt(sos, np.asarray(f, float))
    else:
        xb = signal.detrend(np.asarray(x, float))
        fb = signal.detrend(np.asarray(f, float))
    freqs, Z = tfestimate(xb, -fb if sign == "human" else fb, fs, segments)
    # coherence from MATLAB's eight segments: with only four averages the coherence of two
    # unrelated signals often exceeds 0.5, with eight it almost never does
    f8, c8 = mscohere(xb, fb, fs, 8)
    coh = np.interp(freqs, f8, c8)
    _, pxx = signal.welch(xb, fs=fs, **spectral_args(len(xb), segments))
    band = (freqs >= f_min) & (freqs > 0) & (freqs <= min(f_max, 0.45 * fs))
    # bins more than 30 dB below the strongest excited bin only carry leakage: their Z is a
    # ratio of two tiny numbers, which a relative cost would let dominate
    strong = pxx >= 1e-3 * (pxx[band].max() if band.any() else np.inf)
    sel = band & strong & (coh >= min_coherence) & np.isfinite(Z)
    if sel.sum() < 3:
        return _nan_fit(model, freqs, Z, coh)
    w = np.clip(coh[sel], 0, 0.9999)
    # inverse variance of the H1 estimate, γ²/(1−γ²), times the input power: a bin that only
    # sees a probe tone through the window's side lobes carries that tone's Z at the wrong
    # frequency (leakage bias) and has little power
    w = w / (1 - w) * pxx[sel] / pxx[sel].max()
    om = 2 * np.pi * freqs[sel]
    z = Z[sel]
    # Fit in the frequency domain on *windowed time-domain regressors*: with the window w,
    # FFT(w·(−f)) = K·FFT(w·x) + D·FFT(w·ẋ) + M·FFT(w·ẍ) holds exactly at every bin, whereas
    # Z_k = FFT(w·(−f))_k / FFT(w·x)_k = K − Mω_k² + jDω_k only holds at a tone's own frequency:
    # the bins beside a tone (its main lobe) carry that tone's impedance at the wrong ω, which
    # biased K low by ~ the lobe width (−4…−9 % for a soft arm on a 6-s record, noise-free).
    # ẋ, ẍ: five-point central differences (error (ωΔt)⁴/30: < 1e-4 at 20 Hz and 500 Hz).
    yb = -fb if sign == "human" else fb
    regs, Fw, win, nfft = _windowed_regressors(xb, yb, fs, segments)
    Ac = regs[sel]                                   # (bins, [M, D, K]) complex
    A = np.vstack([Ac.real, Ac.imag])
    b = np.concatenate([Fw[sel].real, Fw[sel].imag])
    lo = [BOUNDS3[k][0] for k in ("mass", "damping", "stiffness")]
    hi = [BOUNDS3[k][1] for k in ("mass", "damping", "stiffness")]
    scale = np.array([1.0 / np.median(om) ** 2, 1.0 / np.median(om), 1.0]) / np.median(
        np.abs(Ac[:, 2]))
    mag = np.abs(Fw[sel])
    sw = np.sqrt(np.concatenate([w, w])) / np.concatenate([mag, mag])
    free = np.linalg.lstsq((A * sw[:, None]) / scale, b * sw, rcond=None)[0] / scale
    if free[0] < 0:
        # −F/X with a negative mass: the force causes the motion (a robot's admittance, e.g.
        # no probe in a closed loop), not an arm reacting to imposed motion
        out = _nan_fit(model, freqs, Z, coh)
        out.info["reason"] = (f"unconstrained fit has negative mass ({free[0]:.3g} kg): the "
                              "motion follows the force (robot admittance), no arm excitation")
        return out
    theta = None
    for _ in range(2):  # IRLS: relative to |F_exp|, then to |F_model|
        sw = np.sqrt(np.concatenate([w, w])) / np.concatenate([mag, mag])
        res = optimize.lsq_linear((A * sw[:, None]) / scale, b * sw,
                                  bounds=(np.array(lo) * scale, np.array(hi) * scale))
        theta = res.x / scale
        mag = np.maximum(np.abs(Ac @ theta), 1e-12 * np.max(np.abs(Fw[sel])))
    M, D, K = theta
    # covariance of the weighted fit (sandwich form, the weights are not inverse variances):
    # the per-bin variance of the H1 estimate is S_nn/S_xx, with S_nn the spectrum of the
    # fitted model's *time-domain* force residual (noise only: unlike the residual in Z it
    # does not contain the leakage mismatch of bins beside a tone), smoothed over ±0.5 Hz.
    std = _fit_std(regs, Fw, win, nfft, fs, theta, A, sw, scale, sel)
    out = IEFDFit(M, D, K, model="3", n_bins=int(sel.sum()),
                  coherence=float(np.sum(coh[sel] * w) / np.sum(w)), freqs=freqs,
                  response=Z, coh=coh, std=std)
    out.info["band"] = (float(freqs[sel].min()), float(freqs[sel].max()))
    if model == "5":
        out = _fit5(out, om, z, w)
    return out


def _windowed_regressors(xb, yb, fs, segments):
    """``(regs, F, window, nfft)``: FFTs of the windowed ``[ẍ, ẋ, x]`` (``regs``, (bins, 3))
    and of the windowed output ``yb`` — one window over the record (``segments=1``) or the last
    segment of the layout of :func:`spectral_args`."""
    dt = 1.0 / fs
    v = np.gradient(xb, dt)
    a = np.gradient(v, dt)
    v[2:-2] = (-xb[4:] + 8 * xb[3:-1] - 8 * xb[1:-3] + xb[:-4]) / (12 * dt)
    a[2:-2] = (-xb[4:] + 16 * xb[3:-1] - 30 * xb[2:-2] + 16 * xb[1:-3] - xb[:-4]) / (12 * dt**2)
    kw = spectral_args(len(xb), segments)
    win, nfft = kw["window"], kw["nfft"]
    L = len(win)
    regs = np.stack([np.fft.rfft(win * s[-L:], nfft) for s in (a, v, xb)], axis=1)
    return regs, np.fft.rfft(win * yb[-L:], nfft), win, nfft


def _fit_std(regs, Fw, win, nfft, fs, theta, A, sw, scale, sel) -> np.ndarray:
    """Standard deviations of ``(M, D, K)`` of the relative fit (see :func:`fit_axis`)."""
    # residual spectrum of the fitted model (noise only), smoothed over ±0.5 Hz → S_nn·Σw²
    R = Fw - regs @ theta
    half = max(1, int(round(0.5 * nfft / fs)))
    snn = np.convolve(np.abs(R) ** 2, np.ones(2 * half + 1) / (2 * half + 1), mode="same")
    # noise of bins k, l of one window is correlated: E[N_k N_l*] = S · ρ(k − l) Σw², with
    # ρ the normalised DFT of w² — so the full covariance of the selected bins is used
    k = np.flatnonzero(sel)
    C = np.fft.fft(win**2, nfft)
    rho = C[(k[:, None] - k[None, :]) % nfft] / C[0]
    c = np.sqrt(snn[k][:, None] * snn[k][None, :]) * rho
    Sig = 0.5 * np.block([[c.real, -c.imag], [c.imag, c.real]])
    W = sw**2                      # sw: per row (real rows, then imaginary rows)
    As = A / scale
    try:
        G = np.linalg.inv(As.T @ (As * W[:, None]))
    except np.linalg.LinAlgError:
        return np.full(3, np.inf)
    AW = As * W[:, None]
    cov = G @ (AW.T @ Sig @ AW) @ G
    return np.sqrt(np.maximum(np.diag(cov), 0.0)) / scale


def _fit5(fit3: IEFDFit, om, z, w) -> IEFDFit:
    """Bounded nonlinear least squares of eq. 3.29 (relative error), started from the
    three-parameter fit with a stiff grip (multi-start over the grip stiffness)."""
    s = 1j * om
    h_exp = 1.0 / z
    sw = np.sqrt(w)

    def resid(p):
        M, b1, k1, b2, k2 = np.exp(p)
        r = (h_arm5(s, M, b1, k1, b2, k2) - h_exp) / np.abs(h_exp) * sw
        return np.concatenate([r.real, r.imag])

    lo = np.log([0.05, 0.5, 10.0, 0.1, 1.0])
    hi = np.log([20.0, 5000.0, 1e6, 500.0, 2e4])
    best = None
    M0, D0, K0 = (max(v, 1e-2) for v in (fit3.mass, fit3.damping, fit3.stiffness))
    for grip in (3.0, 10.0, 50.0):
        p0 = np.clip(np.log([M0, grip * D0, grip * K0, D0, K0]), lo + 1e-6, hi - 1e-6)
        r = optimize.least_squares(resid, p0, bounds=(lo, hi), x_scale=1.0, max_nfev=400)
        if best is None or r.cost < best.cost:
            best = r
    M, b1, k1, b2, k2 = np.exp(best.x)
    return IEFDFit(M, b2, k2, model="5",
                   params5={"M": M, "b1": b1, "k1": k1, "b2": b2, "k2": k2},
                   n_bins=fit3.n_bins, coherence=fit3.coherence, freqs=fit3.freqs,
                   response=fit3.response, coh=fit3.coh)


def _fit_thesis(x, f, fs, model, x0) -> IEFDFit:
    """Thesis Algorithm 2: H = tfestimate(f, x), W = mscohere(f, x), eq. 3.30 summed over every
    bin (absolute complex error), bounded SLSQP from a start guess (fmincon stand-in)."""
    freqs, H = tfestimate(f, x, fs)
    _, W = mscohere(f, x, fs)
    ok = np.isfinite(H) & (freqs > 0)
    s = 2j * np.pi * freqs[ok]
    h, w = H[ok], W[ok]
    if model == "3":
        p0 = np.array([1.0, 1.0, 1.0] if x0 is None else x0, float)

        def cost(p):
            with np.errstate(all="ignore"):
                v = float(np.sum(w * np.abs(h - 1.0 / (p[0] * s**2 + p[1] * s + p[2])) ** 2))
            return v if np.isfinite(v) else 1e30

        bounds = [(0, None)] * 3
    else:
        p0 = np.array([1.0] * 5 if x0 is None else x0, float)

        def cost(p):
            with np.errstate(all="ignore"):
                hm = h_arm5(s, *p)
            v = float(np.sum(w * np.abs(h - hm) ** 2))
            return v if np.isfinite(v) else 1e30

        bounds = [(1e-9, None)] * 5
    r = optimize.minimize(cost, p0, method="SLSQP", bounds=bounds)
    p = r.x
    info = {"iterations": int(r.nit), "cost_start": cost(p0), "cost_end": float(r.fun),
            "message": str(r.message)}
    if model == "3":
        return IEFDFit(p[0], p[1], p[2], model="3", n_bins=int(ok.sum()),
                       coherence=float(np.mean(w)), freqs=freqs, response=H, coh=W, info=info)
    M, b1, k1, b2, k2 = p
    return IEFDFit(M, b2, k2, model="5",
                   params5={"M": M, "b1": b1, "k1": k1, "b2": b2, "k2": k2},
                   n_bins=int(ok.sum()), coherence=float(np.mean(w)), freqs=freqs, response=H,
                   coh=W, info=info)


def time_domain_fit(traj, sign: str = "human") -> np.ndarray:
    """Least-squares ``M, D, K`` per axis in the time domain, ``(3, 3)`` (rows x, y, z).

    Regresses the force on ``[ẍ, ẋ, x]`` (central differences, all samples, offsets removed)
    with the sign convention of :func:`fit_axis`. It assumes the intention is at rest, so it is
    only meaningful on data like the thesis' synthetic ``F = m a``; the experiment uses it to
    show what that data contains (mass only).
    """
    if sign not in ("human", "applied"):
        raise CocarryError(f"sign: expected 'human' or 'applied', got {sign!r}")
    t, x, f, dt = check_xf(traj)
    v = np.gradient(x, dt, axis=0, edge_order=2)
    a = np.gradient(v, dt, axis=0, edge_order=2)
    out = np.full((3, 3), np.nan)
    for j in range(3):
        if np.ptp(x[:, j]) < 1e-9:
            continue
        A = np.column_stack([a[:, j], v[:, j], x[:, j] - x[:, j].mean(), np.ones(len(t))])
        y = f[:, j] if sign == "applied" else -f[:, j]
        out[j] = np.linalg.lstsq(A, y, rcond=None)[0][:3]
    return out


def iefd(traj, model: str = "3", cost: str = "relative", min_motion: float = 1e-4,
         **kw) -> list[IEFDFit | None]:
    """Fit every axis of a :class:`~cocarry.trajectories.Trajectory` (position + force).

    Axes whose position range is below ``min_motion`` [m] are not fitted (``None``; the thesis
    tables' NaN). ``kw`` goes to :func:`fit_axis` (``f_min``, ``f_max``, ``min_coherence``).
    """
    t, x, f, dt = check_xf(traj, min_samples=64)
    fits = []
    for j in range(3):
        if np.ptp(x[:, j]) < min_motion:
            fits.append(None)
            continue
        fits.append(fit_axis(x[:, j], f[:, j], 1.0 / dt, model=model, cost=cost, **kw))
    return fits


def validate(traj, fits, thesis: bool = False) -> np.ndarray:
    """Force re-simulated from the estimates, ``(n, 3)``.

    ``thesis=True``: eq. 3.34, ``f_exp = k x + b ẋ`` (no mass, no intention, raw positions).
    Otherwise the in-band model force ``−(M ẍ + D ẋ + K x)`` of the band-passed motion — compare
    it with the band-passed measured force (:func:`band_pass`).
    """
    t, x, f, dt = check_xf(traj)
    v = np.gradient(x, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    out = np.full_like(x, np.nan)
    xb, vb, ab = (band_pass(s, dt) for s in (x, v, a))
    for j, fit in enumerate(fits):
        if fit is None or not fit.ok:
            continue
        if thesis:
            out[:, j] = fit.stiffness * x[:, j] + fit.damping * v[:, j]
        else:
            out[:, j] = -(fit.mass * ab[:, j] + fit.damping * vb[:, j] + fit.stiffness * xb[:, j])
    return out


def band_pass(sig, dt: float, band=(2.5, 40.0)) -> np.ndarray:
    """Zero-phase Butterworth band-pass (order 4 each edge) along axis 0 — for validation."""
    sig = as_samples(sig, "signal")
    fs = 1.0 / dt
    hi = min(band[1], 0.45 * fs)
    sos = signal.butter(4, [band[0], hi], "bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, sig, axis=0)


def fits_to_estimate(fits) -> ImpedanceEstimate:
    """Per-axis fits → :class:`ImpedanceEstimate` (NaN where an axis was not fitted)."""
    get = {k: np.array([np.nan if ft is None else getattr(ft, k) for ft in fits])
           for k in ("mass", "damping", "stiffness")}
    if any(ft is not None and ft.std is not None for ft in fits):
        for i, k in enumerate(("mass", "damping", "stiffness")):
            get[k + "_std"] = np.array([np.nan if ft is None or ft.std is None else ft.std[i]
                                        for ft in fits])
    return ImpedanceEstimate(**get)


class IEFDWindowed(OnlineEstimator):
    """Windowed IEFD for online use: refit the last ``window`` seconds every ``hop`` seconds.

    ``step`` is cheap between refits; a refit costs a few milliseconds (run it off the 500 Hz
    thread in a real controller). Until the first window is full the estimate is NaN. Python
    only: the compiled cycle calls it back (``python`` kind of :mod:`cocarry.core.estimator`).
    """

    def __init__(self, dt: float = DEFAULT_DT, model: str = "3", window: float = 4.0,
                 hop: float = 0.5, **fit_kw):
        super().__init__(dt)
        if model not in ("3", "5"):
            raise CocarryError(f"model: expected '3' or '5', got {model!r}")
        self.model = model
        self.name = "iefd" if model == "3" else "iefd5"
        self.window = positive(window, "window")
        self.hop = positive(hop, "hop")
        self._n = int(round(self.window / self.dt))
        if self._n < 64:
            raise CocarryError(f"window: {window} s holds fewer than 64 samples")
        self._hop = max(1, int(round(self.hop / self.dt)))
        self.fit_kw = fit_kw
        self.reset()

    def _reset(self) -> None:
        self._buf = np.zeros((self._n, 6))
        self._k = 0
        nan = np.full(3, np.nan)
        self._est = ImpedanceEstimate(mass=nan, damping=nan, stiffness=nan)

    def _step(self, x, f) -> ImpedanceEstimate:
        self._buf[self._k % self._n, :3] = x
        self._buf[self._k % self._n, 3:] = f
        self._k += 1
        if self._k >= self._n and (self._k - self._n) % self._hop == 0:
            i = self._k % self._n
            data = np.roll(self._buf, -i, axis=0)
            fits = []
            for j in range(3):
                if np.ptp(data[:, j]) < 1e-6:
                    fits.append(None)
                    continue
                fits.append(fit_axis(data[:, j], data[:, 3 + j], 1.0 / self.dt,
                                     model=self.model, **self.fit_kw))
            self._est = fits_to_estimate(fits)
        return self._est

    def run(self, traj) -> ImpedanceTrack:
        """Windowed estimates over a whole trajectory."""
        t, x, f, dt = check_xf(traj)
        if abs(dt - self.dt) > 1e-3 * self.dt:
            raise CocarryError(f"trajectory sample time {dt} s differs from dt={self.dt} s")
        self.reset()
        ests = [self.step(xk, fk) for xk, fk in zip(x, f, strict=True)]
        return ImpedanceTrack.from_steps(self.name, t, ests)
