"""Which parameters do the data determine? Excited band and per-parameter confidence.

The user does not tell the estimators where the probe is. This module finds it from the data —
the band where the robot's motion has power above the voluntary band (``f_min`` = 2.5 Hz) — and
uses the physics of ``Z(jω) = K − Mω² + jDω`` to explain an estimate the data cannot support:
stiffness dominates ``|Z|`` at low frequency, mass at high frequency, so a probe only at 15–20 Hz
on a heavy, compliant arm leaves ``K`` a fraction of a percent of the measured impedance, below
what the sensor noise resolves.

:func:`judge` applies the rule used by :func:`cocarry.impedance.estimate` for ``online`` and
``iefd``: a parameter whose standard deviation exceeds ``rel_std`` (default 10 %) of its
estimate is *undetermined*: reported as ``None`` (null in the CLI's JSON) with its std and a
reason naming the excited band and the share of that term in ``|Z|`` there.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from .._validation import positive
from ..errors import CocarryError

__all__ = ["excited_band", "judge", "term_shares"]

_NAMES = ("mass", "damping", "stiffness")


def excited_band(x, dt: float, f_min: float = 2.5, f_max: float = 40.0,
                 floor_db: float = 20.0, min_rms: float = 1e-4) -> list[dict | None]:
    """Per axis, the band where the motion ``x`` ``(n, 3)`` [m] carries power above ``f_min``.

    The position is high-passed (zero-phase Butterworth, 0.8 ``f_min``) to remove the voluntary
    motion, its Welch spectrum (1-s Hann segments) is taken, and the bins between ``f_min`` and
    ``f_max`` within ``floor_db`` of the strongest one form the excited band. Returns, per axis,
    ``{'band': (lo, hi) Hz, 'freqs': bins, 'weights': power share, 'rms': band-passed RMS [m]}``
    or ``None`` when the axis has no motion above ``f_min`` (band-passed RMS below ``min_rms``,
    default 0.1 mm — the online estimator's excitation threshold; the leakage of a voluntary
    reach through the high-pass is below it).
    """
    x = np.asarray(x, float)
    if x.ndim != 2 or x.shape[1] != 3 or not np.all(np.isfinite(x)):
        raise CocarryError(f"x: expected a finite (n, 3) array, got shape {x.shape}")
    dt = positive(dt, "dt")
    fs = 1.0 / dt
    if len(x) < 64:
        raise CocarryError(f"too few samples to find the excited band: {len(x)} < 64")
    sos = signal.butter(4, 0.8 * f_min, "highpass", fs=fs, output="sos")
    xb = signal.sosfiltfilt(sos, x, axis=0)
    nper = min(len(x), int(round(fs)))
    freqs, pxx = signal.welch(xb, fs=fs, nperseg=nper, axis=0)
    band = (freqs >= f_min) & (freqs <= min(f_max, 0.45 * fs))
    out = []
    for j in range(3):
        p = pxx[:, j]
        rms = float(np.std(xb[:, j]))
        if not band.any() or rms < min_rms or p[band].max() <= 0:
            out.append(None)
            continue
        sel = band & (p >= p[band].max() * 10 ** (-floor_db / 10))
        fsel = freqs[sel]
        w = p[sel] / p[sel].sum()
        out.append({"band": (float(fsel.min()), float(fsel.max())), "freqs": fsel,
                    "weights": w, "rms": rms})
    return out


def term_shares(M: float, D: float, K: float, freqs, weights) -> dict:
    """Power-weighted share of each term in ``|Z(jω)|`` over the excited bins:
    ``K/|Z|``, ``Dω/|Z|``, ``Mω²/|Z|`` (values clipped at 0)."""
    M, D, K = (max(float(v), 0.0) if np.isfinite(v) else 0.0 for v in (M, D, K))
    om = 2 * np.pi * np.asarray(freqs, float)
    mag = np.maximum(np.abs(K - M * om**2 + 1j * D * om), 1e-12)
    w = np.asarray(weights, float)
    return {"stiffness": float(np.sum(w * K / mag)), "damping": float(np.sum(w * D * om / mag)),
            "mass": float(np.sum(w * M * om**2 / mag))}


def judge(est, x, dt: float, rel_std: float = 0.10, systematic: float = 0.005):
    """Null the parameters the data do not determine (see the module docstring).

    ``est`` is an :class:`~cocarry.impedance.ImpedanceEstimate` with stds. Besides the
    statistical std, a systematic relative error ``systematic`` (default 0.5 %) of the measured
    impedance (force calibration, differentiation, timing) is propagated to every parameter:
    a relative error ε of ``|Z|`` moves parameter ``p`` by ``ε·p/share_p``, where ``share_p`` is
    its term's share of ``|Z|`` over the excited band, and is added in quadrature to the std.
    This is what makes a stiffness that is 0.7 % of ``|Z|`` undetermined even when the
    statistical std is small. Returns
    ``(estimate, undetermined, bands)``: a copy with ``None``-equivalent NaN where undetermined
    (stds kept), ``{axis: {parameter: reason}}``, and the excited band per axis.
    """
    from .base import ImpedanceEstimate

    rel_std = positive(rel_std, "rel_std")
    bands = excited_band(x, dt)
    vals = {n: (None if getattr(est, n) is None else np.array(getattr(est, n), float))
            for n in _NAMES}
    stds = {n: getattr(est, n + "_std") for n in _NAMES}
    undetermined = {}
    for j, ax in enumerate("xyz"):
        if any(vals[n] is None or stds[n] is None for n in _NAMES):
            continue
        v = {n: vals[n][j] for n in _NAMES}
        s = {n: stds[n][j] for n in _NAMES}
        b = bands[j]
        shares = term_shares(v["mass"], v["damping"], v["stiffness"], b["freqs"],
                             b["weights"]) if b else None
        if shares:
            for n in _NAMES:
                if np.isfinite(v[n]) and np.isfinite(s[n]):
                    sys_n = systematic * abs(v[n]) / max(shares[n], 1e-9)
                    s[n] = float(np.hypot(s[n], sys_n))
                    stds[n] = np.array(stds[n], float)
                    stds[n][j] = s[n]
        for n in _NAMES:
            if not np.isfinite(v[n]):
                continue
            if np.isfinite(s[n]) and s[n] <= rel_std * abs(v[n]):
                continue
            where = (f"the motion excites {b['band'][0]:.1f}–{b['band'][1]:.1f} Hz, where the "
                     f"{n} term is {100 * shares[n]:.2g} % of |Z|" if b else
                     "the motion has no power above 2.5 Hz (no probe)")
            ratio = s[n] / abs(v[n]) if abs(v[n]) > 0 else np.inf
            size = (f"std {100 * ratio:.0f} % of the value" if ratio < 10 else
                    "std more than ten times the value")
            undetermined.setdefault(ax, {})[n] = (
                f"{n} not determined by the data: {v[n]:.3g} ± {s[n]:.2g} ({size} > "
                f"{100 * rel_std:.0f} %); {where}")
            vals[n][j] = np.nan
    out = ImpedanceEstimate(**vals, **{n + "_std": stds[n] for n in _NAMES})
    return out, undetermined, bands
