"""Forces from motion (thesis eq. 3.8) and a force-sensor noise model measured on the UR10e.

``F = m · a``: the thesis' synthetic "human force" for a minimum-jerk trajectory (1 kg for ARX,
5 kg for the NARX network). Real wrist-sensor readings add noise and a bias; :class:`SensorNoise`
reproduces both, seeded, with defaults measured on the resting segments of the thesis' real
recordings (:func:`measure_sensor_noise`, ``cocarry inspect``; numbers in ``docs/data.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import DEFAULT_DT
from .._validation import as_array, as_samples, in_range, positive
from ..errors import CocarryError

__all__ = [
    "MEASURED_UR10E_NOISE",
    "SensorNoise",
    "force_from_acceleration",
    "measure_sensor_noise",
    "rest_segments",
]


def force_from_acceleration(acceleration, mass: float = 1.0) -> np.ndarray:
    """``F = m a`` (thesis eq. 3.8); ``acceleration`` is ``(n, n_axes)`` [m/s²], mass in kg."""
    acc = as_samples(acceleration, "acceleration")
    return positive(mass, "mass") * acc


@dataclass
class SensorNoise:
    """Additive force-sensor error: bias + slow drift + coloured Gaussian noise, per axis.

    ``e[k] = bias + d[k] + n[k]`` with

    * ``n`` an AR(1) process ``n[k] = ρ n[k-1] + w[k]``, scaled so that its stationary standard
      deviation is ``std`` (per axis, N); ``ρ = ar`` is the lag-1 correlation *per sample at the
      rate the noise is generated*;
    * ``d`` a random walk with ``drift_std`` N/√s (0 = no drift), modelling the UR sensor's slow
      thermal drift;
    * ``bias`` a constant (N) — the offset of an un-zeroed sensor.

    Defaults are the levels in :data:`MEASURED_UR10E_NOISE` with zero bias (a freshly zeroed
    sensor); pass ``bias`` to simulate an un-zeroed one.
    """

    std: tuple[float, float, float] = (0.35, 0.22, 0.20)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ar: float = 0.2
    drift_std: float = 0.0
    seed: int | None = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self.std = tuple(float(v) for v in as_array(self.std, "std", ndim=1))
        self.bias = tuple(float(v) for v in as_array(self.bias, "bias", ndim=1))
        if len(self.std) != len(self.bias):
            raise CocarryError(f"std and bias need the same number of axes "
                               f"({len(self.std)} vs {len(self.bias)})")
        if any(s < 0 for s in self.std):
            raise CocarryError(f"std: must be >= 0, got {self.std}")
        self.ar = in_range(self.ar, "ar", -0.999, 0.999)
        self.drift_std = positive(self.drift_std, "drift_std", allow_zero=True)
        self._rng = np.random.default_rng(self.seed)

    def sample(self, n_samples: int, dt: float = DEFAULT_DT) -> np.ndarray:
        """``(n_samples, n_axes)`` of sensor error [N] at sample time ``dt`` [s]."""
        if int(n_samples) != n_samples or n_samples < 0:
            raise CocarryError(f"n_samples: must be a non-negative integer, got {n_samples}")
        n_samples = int(n_samples)
        dt = positive(dt, "dt")
        std = np.asarray(self.std)
        w = self._rng.standard_normal((n_samples, std.size)) * std * np.sqrt(1 - self.ar**2)
        if self.ar != 0.0 and n_samples:
            from scipy.signal import lfilter

            # stationary start: first sample drawn from the stationary distribution
            w[0] = self._rng.standard_normal(std.size) * std
            w = lfilter([1.0], [1.0, -self.ar], w, axis=0)
        err = w + np.asarray(self.bias)
        if self.drift_std > 0 and n_samples:
            steps = self._rng.standard_normal((n_samples, std.size)) * self.drift_std * np.sqrt(dt)
            err += np.cumsum(steps, axis=0)
        return err

    def apply(self, force, dt: float = DEFAULT_DT) -> np.ndarray:
        """``force + error`` for a ``(n, n_axes)`` force [N]."""
        f = as_samples(force, "force", n_axes=len(self.std))
        return f + self.sample(f.shape[0], dt)


MEASURED_UR10E_NOISE = {"std": (0.35, 0.22, 0.20), "ar": 0.2, "bias_range": (0.4, 3.2)}
"""Noise measured at rest on the thesis' UR10e recordings (``docs/data.md``): standard deviation
0.35 / 0.22 / 0.20 N (x / y / z of the TCP frame; pooled over the three untouched resting
segments of both recordings, 128 samples), lag-1 correlation 0.05–0.44 (0.2 used), zero bias
(the bias of an un-zeroed sensor was 0.4–3.2 N per axis; pass it explicitly to simulate one)."""


def rest_segments(position, threshold: float = 5e-5, margin: int = 5, min_length: int = 15):
    """Index slices where the position moves less than ``threshold`` metres per sample.

    Returns a list of ``slice`` objects at least ``min_length`` samples long, shrunk by ``margin``
    samples at each end to stay clear of the onset of motion.
    """
    pos = as_samples(position, "position")
    if pos.shape[0] < 3:
        return []
    step = np.linalg.norm(np.gradient(pos, axis=0), axis=1)
    still = step < threshold
    out = []
    k = 0
    n = len(still)
    while k < n:
        if not still[k]:
            k += 1
            continue
        j = k
        while j < n and still[j]:
            j += 1
        a, b = k + (margin if k > 0 else 0), j - (margin if j < n else 0)
        if b - a >= min_length:
            out.append(slice(a, b))
        k = j
    return out


def measure_sensor_noise(force, position, touch_threshold: float = 1.0, **kwargs) -> dict:
    """Noise statistics of ``force`` over the resting segments of ``position``.

    For each resting segment (see :func:`rest_segments`; ``kwargs`` are passed on) the mean is the
    sensor's bias and the deviation from the segment's mean is noise. A segment whose force varies
    by more than ``touch_threshold`` N (standard deviation, any axis) is skipped: the robot stands
    still but a hand is on it (e.g. the grasp before a movement). Returns per-axis ``std``
    (pooled over segments, one degree of freedom per segment for its mean), ``bias`` (per
    segment), lag-1 autocorrelation ``lag1`` (pooled), the ``segments`` used and ``n_samples``.
    """
    return measure_sensor_noise_pooled([(force, position)], touch_threshold, **kwargs)


def measure_sensor_noise_pooled(recordings, touch_threshold: float = 1.0, **kwargs) -> dict:
    """:func:`measure_sensor_noise` pooled over several ``(force, position)`` recordings.

    Resting segments are found in each recording separately; ``segments`` lists
    ``(recording index, start, stop)`` when more than one recording is given.
    """
    sum_sq = lag_num = lag_den = None
    biases, used, n_total, n_segs = [], [], 0, 0
    for r, (force, position) in enumerate(recordings):
        f = as_samples(force, f"force[{r}]")
        segs = [s for s in rest_segments(position, **kwargs)
                if np.all(f[s].std(axis=0) <= touch_threshold)]
        for s in segs:
            seg = f[s]
            x = seg - seg.mean(axis=0)
            if sum_sq is None:
                sum_sq = np.zeros(f.shape[1])
                lag_num = np.zeros(f.shape[1])
                lag_den = np.zeros(f.shape[1])
            sum_sq += np.sum(x * x, axis=0)
            lag_num += np.sum(x[1:] * x[:-1], axis=0)
            lag_den += np.sum(x * x, axis=0)
            biases.append(seg.mean(axis=0))
            used.append((s.start, s.stop) if len(recordings) == 1 else (r, s.start, s.stop))
            n_total += seg.shape[0]
            n_segs += 1
    if not n_segs:
        raise CocarryError("no untouched resting segment found: cannot measure sensor noise")
    return {
        "std": np.sqrt(sum_sq / (n_total - n_segs)),
        "lag1": lag_num / lag_den,
        "bias": np.array(biases),
        "segments": used,
        "n_samples": int(n_total),
    }
