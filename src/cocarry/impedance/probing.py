"""A small perturbation probe superimposed on the robot's commanded motion.

The human's intention is slow (below ~2 Hz) while the arm's impedance acts at all frequencies, so
a few millimetres of motion *above* the voluntary band make stiffness, damping and mass
identifiable while the human moves (see ``docs/impedance.md``). The probe is a periodic position
offset ``p(t)`` per axis (base frame, metres) with analytic first and second derivatives; the
controller adds it to its commanded position. It is off unless a controller is configured to use
it.

Signal types (``kind``):

``multisine``
    ``n_tones`` sines log-spaced over ``band`` (on the FFT grid of one period, so the signal is
    exactly periodic), amplitudes ∝ f^-tilt; the axes' tones are one frequency bin apart, so the
    axes are uncorrelated with each other.
``noise``
    Band-limited random noise: every frequency bin in ``band`` with a random complex amplitude.
``chirp``
    A logarithmic sweep through ``band`` once per period (band-limited to make it periodic and
    smooth); the axes are shifted by a third of a period.
``sine``
    One sine at ``band[0]`` Hz.

Each axis is scaled so that its peak offset is ``amplitude``. The probe fades in over ``fade``
seconds (raised cosine) from ``start``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import in_range, positive
from ..errors import CocarryError

__all__ = ["KINDS", "Probe", "probe"]

KINDS = ("multisine", "noise", "chirp", "sine")
_FS = 1000.0  # table rate [Hz]: 500 Hz controller steps fall exactly on table points


@dataclass
class Probe:
    """Periodic position perturbation (see the module docstring).

    Parameters
    ----------
    amplitude: peak offset per axis [m] (default 4 mm).
    band: ``(f_low, f_high)`` [Hz] of the excitation (default 3–10 Hz).
    kind: one of :data:`KINDS`.
    axes: which of x, y, z are probed.
    n_tones: number of tones per axis for ``multisine``.
    period: repetition period [s] (sets the frequency resolution ``1/period``).
    start, fade: onset time and raised-cosine fade-in duration [s].
    tilt: spectral tilt, tone amplitude ∝ f^-tilt (``multisine``/``noise``); the default 1.5 puts
        more displacement at low frequencies, where stiffness dominates the arm's impedance.
    seed: random phases / amplitudes.
    """

    amplitude: float = 0.004
    band: tuple[float, float] = (3.0, 10.0)
    kind: str = "multisine"
    axes: tuple[bool, bool, bool] = (True, True, True)
    n_tones: int = 3
    period: float = 10.0
    start: float = 0.0
    fade: float = 0.25
    tilt: float = 1.5
    seed: int | None = 0
    _table: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.amplitude = in_range(self.amplitude, "amplitude", 0.0, 0.05)
        if self.kind not in KINDS:
            raise CocarryError(f"kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        try:
            lo, hi = (float(b) for b in self.band)
        except (TypeError, ValueError):
            raise CocarryError(f"band: expected (f_low, f_high) in Hz, got {self.band!r}") from None
        self.period = positive(self.period, "period")
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo and
                (hi > lo or self.kind == "sine") and hi < _FS / 4):
            raise CocarryError(f"band: need 0 < f_low < f_high < {_FS / 4:g} Hz, got {self.band}")
        if lo < 2.0 / self.period:
            raise CocarryError(f"band: f_low {lo} Hz is below two periods' resolution "
                               f"({2.0 / self.period:g} Hz); use a longer period")
        self.band = (lo, hi)
        self.axes = tuple(bool(a) for a in self.axes)
        if len(self.axes) != 3:
            raise CocarryError("axes: expected three booleans (x, y, z)")
        if int(self.n_tones) != self.n_tones or self.n_tones < 1:
            raise CocarryError(f"n_tones: must be a positive integer, got {self.n_tones}")
        self.n_tones = int(self.n_tones)
        self.start = float(self.start)
        self.fade = positive(self.fade, "fade", allow_zero=True)
        self.tilt = in_range(self.tilt, "tilt", -3.0, 3.0)
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        n = int(round(self.period * _FS))
        freqs = np.fft.rfftfreq(n, 1.0 / _FS)
        rng = np.random.default_rng(self.seed)
        lo, hi = self.band
        spec = np.zeros((3, freqs.size), complex)
        inband = np.flatnonzero((freqs >= lo - 1e-9) & (freqs <= hi + 1e-9))
        if self.kind == "multisine":
            # per axis n_tones log-spaced tones; axis j is shifted by j bins so the axes never
            # share a frequency (uncorrelated over a period)
            want = np.geomspace(lo, hi, self.n_tones) if self.n_tones > 1 else np.array([lo])
            for j in range(3):
                mine = np.unique(np.clip(np.round(want * self.period).astype(int) + j,
                                         inband[0], inband[-1]))
                spec[j, mine] = (np.exp(2j * np.pi * rng.random(mine.size))
                                 * (freqs[mine] / lo) ** -self.tilt)
        elif self.kind == "noise":
            for j in range(3):
                spec[j, inband] = ((rng.standard_normal(inband.size)
                                    + 1j * rng.standard_normal(inband.size))
                                   * (freqs[inband] / lo) ** -self.tilt)
        elif self.kind == "chirp":
            tt = np.arange(n) / _FS
            k = np.log(hi / lo) / self.period
            sweep = np.sin(2 * np.pi * lo * (np.exp(k * tt) - 1) / k)
            s = np.fft.rfft(sweep)
            s[(freqs < lo) | (freqs > hi)] = 0.0
            for j in range(3):
                spec[j] = s * np.exp(-2j * np.pi * freqs * j * self.period / 3)
        else:  # sine
            b = int(round(lo * self.period))
            spec[:, b] = 1.0
        table = np.zeros((3, 3, n))  # (order, axis, sample)
        for j in range(3):
            if not self.axes[j] or self.amplitude == 0:
                continue
            for order in range(3):
                table[order, j] = np.fft.irfft(spec[j] * (2j * np.pi * freqs) ** order, n)
            peak = np.abs(table[0, j]).max()
            table[:, j] /= peak / self.amplitude
        self._table = table
        self._n = n

    # ------------------------------------------------------------------ evaluation
    def _fade(self, t):
        """Raised-cosine weight and its first two derivatives at times ``t``."""
        t = np.asarray(t, float)
        if self.fade == 0:
            w = (t >= self.start).astype(float)
            return w, np.zeros_like(w), np.zeros_like(w)
        u = np.clip((t - self.start) / self.fade, 0.0, 1.0)
        inside = (u > 0) & (u < 1)
        w = 0.5 - 0.5 * np.cos(np.pi * u)
        dw = np.where(inside, 0.5 * np.pi / self.fade * np.sin(np.pi * u), 0.0)
        ddw = np.where(inside, 0.5 * (np.pi / self.fade) ** 2 * np.cos(np.pi * u), 0.0)
        return w, dw, ddw

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Offset, velocity and acceleration of the probe at times ``t``: three ``(n, 3)``."""
        t = np.atleast_1d(np.asarray(t, float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise CocarryError("t: expected a finite 1-D array of times")
        u = ((t - self.start) * _FS) % self._n
        i = np.floor(u).astype(int)
        w = (u - i)[None, :]
        j = (i + 1) % self._n
        s = self._table[:, :, i] * (1 - w) + self._table[:, :, j] * w   # (order, axis, n)
        fw, dfw, ddfw = self._fade(t)
        p = fw * s[0]
        v = fw * s[1] + dfw * s[0]
        a = fw * s[2] + 2 * dfw * s[1] + ddfw * s[0]
        return p.T, v.T, a.T

    def offset(self, t: float) -> np.ndarray:
        """Position offset ``(3,)`` [m] to add to the commanded position at time ``t``."""
        return self.sample([t])[0][0]

    def sequence(self, n_samples: int, dt: float = 0.002, t0: float = 0.0) -> np.ndarray:
        """``(n_samples, 3)`` offsets at ``t0 + k·dt`` — for a controller to superimpose."""
        if int(n_samples) != n_samples or n_samples < 0:
            raise CocarryError(f"n_samples: must be a non-negative integer, got {n_samples}")
        dt = positive(dt, "dt")
        return self.sample(t0 + np.arange(int(n_samples)) * dt)[0]

    def rms(self) -> np.ndarray:
        """RMS offset per axis [m] once faded in."""
        return np.sqrt(np.mean(self._table[0] ** 2, axis=1))

    def peak_acceleration(self) -> np.ndarray:
        """Peak acceleration per axis [m/s²] once faded in (a comfort indicator)."""
        return np.abs(self._table[2]).max(axis=1)


def probe(amplitude: float = 0.004, band=(3.0, 10.0), kind: str = "multisine", **kw) -> Probe:
    """Shorthand for :class:`Probe` (``amplitude`` [m], ``band`` [Hz], ``kind``)."""
    return Probe(amplitude=amplitude, band=tuple(band), kind=kind, **kw)
