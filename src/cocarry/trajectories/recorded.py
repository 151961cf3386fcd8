"""A recorded hand (TCP) path as a smooth, continuous-time motion: the simulated human's
intended path in a scenario (``[trajectory] recording = "file.csv"``).

Recordings are sampled (the thesis recorder at roughly 50 Hz, with a jittering loop period and no
timestamps: ``docs/data.md``), the closed loop needs the intended position and velocity every
2 ms. :class:`RecordedPath` is the piecewise-linear interpolant of the samples **convolved with a
Gaussian** of standard deviation ``smoothing`` (σ, seconds), in closed form:

    x_σ(t) = x_0 + Σ_k Δx_k · [Ψ(t − t_k) − Ψ(t − t_{k+1})] / Δt_k,   Ψ(u) = u Φ(u/σ) + σ φ(u/σ)
    v_σ(t) = Σ_k (Δx_k / Δt_k) · [Φ((t − t_k)/σ) − Φ((t − t_{k+1})/σ)]

(``Φ``/``φ`` the standard normal CDF/density; the path is held at its first and last sample
outside the recording). Why this interpolant:

* the kernel is positive, so every coordinate of ``x_σ(t)`` is a weighted mean of the
  recording's values around ``t`` and **cannot overshoot** them, and ``v_σ(t)`` is a weighted
  mean of the per-interval slopes ``Δx_k/Δt_k``: ``|v_σ| ≤`` the largest slope nearby — no
  spline ringing, no velocity spike that is not in the data;
* it is infinitely differentiable (acceleration and jerk exist for the predictors' oracles);
* it is a low-pass of gain ``exp(−(2π f σ)²/2)``: with the default σ = 0.04 s 0.97 at 1 Hz
  (hand motion) and 0.002 at 14 Hz (the recorder's ripple has a period of 2–3.5 samples, 14–25
  Hz at 50 Hz).

The measurement behind the choice (against a cubic spline, PCHIP and a smoothing spline, on a
synthetic jittered recording and on the thesis files) is ``cocarry experiment real-paths
--interpolants`` (docs/real_paths.md).

:func:`load_recorded_path` reads a file (``project`` or ``thesis`` format), drops the stale rows
a recorder may write before it starts (joint angles that jump while the recorded TCP pose
stays still), applies ``trim`` and ``scale`` and checks the result; every problem is a one-line
:class:`~cocarry.errors.CocarryError`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.special import ndtr

from .._validation import as_array, positive
from ..errors import CocarryError
from .minjerk import SampledMotion, sample_times

__all__ = ["DEFAULT_SMOOTHING", "MIN_SAMPLES", "RecordedPath", "load_recorded_path",
           "stale_leading_rows"]

DEFAULT_SMOOTHING = 0.04
"""Default σ of the Gaussian [s] (docs/real_paths.md: the measurement behind it)."""

MIN_SAMPLES = 10
"""Fewest samples a recording (after trimming) may have."""

PAD_SIGMAS = 4.0
"""The path starts ``PAD_SIGMAS·σ`` before the first sample and ends as long after the last one,
so that the smoothed motion is at rest (speed < 4e-5 of the end slopes) at both ends."""

STALE_JUMP = 0.05
"""A joint jump [rad] between two leading rows with a still TCP pose marks stale rows (while
moving at 0.4 m/s the thesis recordings' joints change by at most ~0.02 rad per row)."""

_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)
_REACH = 8.0      # Φ(8) = 1 − 6e-16: segments farther than 8σ contribute exactly 0 or Δx_k
_BLOCK = 512      # evaluation times per block (bounds the temporary arrays)


def _phi(z):
    return _INV_SQRT_2PI * np.exp(-0.5 * z * z)


class RecordedPath:
    """A sampled path ``(t_k, x_k)`` as a smooth motion of offsets (see the module docstring).

    Parameters
    ----------
    t : ``(n,)`` sample instants [s], strictly increasing (any origin, any spacing)
    position : ``(n, d)`` positions [m]
    smoothing : σ of the Gaussian [s] (> 0)
    meta : free-form description (source file, dropped rows, ...)

    The motion's own time runs from 0 to :attr:`duration`: the first sample sits at
    ``pad = 4σ``, the last at ``duration − pad``. :meth:`evaluate` returns **offsets** from the
    position at time 0 (which is the first sample's value to ~1e-5 of one step), like the
    preset trajectories' offsets from their first waypoint. ``times`` is ``[0, duration]`` (the
    interface of :class:`~cocarry.trajectories.MinimumJerkTrajectory` the scenario uses).
    """

    def __init__(self, t, position, smoothing: float = DEFAULT_SMOOTHING, meta: dict | None = None):
        t = as_array(t, "t", ndim=1)
        x = as_array(position, "position")
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != t.shape[0]:
            raise CocarryError(f"position: expected shape ({t.shape[0]}, d), got {x.shape}")
        if t.shape[0] < 2:
            raise CocarryError("a recorded path needs at least 2 samples")
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.argmax(dt <= 0))
            raise CocarryError(f"t: must be strictly increasing (t[{i}]={t[i]}, "
                               f"t[{i + 1}]={t[i + 1]})")
        self.smoothing = positive(smoothing, "smoothing")
        self.pad = PAD_SIGMAS * self.smoothing
        self.knots = t - t[0] + self.pad                # sample instants on the path's clock
        self.samples = x.copy()
        self._dx = np.diff(x, axis=0)
        self._slope = self._dx / dt[:, None]
        self._cum = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(self._dx, axis=0)])
        self.duration = float(self.knots[-1] + self.pad)
        self.times = np.array([0.0, self.duration])
        self.meta = dict(meta or {})
        self._origin = np.zeros(x.shape[1])
        self._origin = self.evaluate(0.0)

    @property
    def n_dims(self) -> int:
        """Number of coordinates (3 for a hand path)."""
        return self.samples.shape[1]

    def evaluate(self, t, order: int = 0) -> np.ndarray:
        """The ``order``-th derivative (0 = position offset … 3 = jerk) at times ``t`` of the
        path's clock; shape ``t.shape + (n_dims,)``. Times outside ``[0, duration]`` are
        rejected."""
        return self.evaluate_many(t, (order,))[0]

    def evaluate_many(self, t, orders=(0, 1, 2)) -> list[np.ndarray]:
        """Several derivatives at once; see :meth:`evaluate`."""
        orders = tuple(orders)
        if any(o not in range(4) for o in orders):
            raise CocarryError(f"order: must be 0..3, got {orders}")
        tt = as_array(t, "t")
        flat = tt.reshape(-1)
        tol = 1e-9 * max(self.duration, 1.0)
        if flat.size and (flat.min() < -tol or flat.max() > self.duration + tol):
            raise CocarryError(f"t: outside the path's time span [0, {self.duration}] "
                               f"(got {flat.min()} .. {flat.max()})")
        out = [np.empty((flat.size, self.n_dims)) for _ in orders]
        s, kn = self.smoothing, self.knots
        for b0 in range(0, flat.size, _BLOCK):
            tb = flat[b0:b0 + _BLOCK]
            # segments k in [lo, hi) matter; those before lo are fully passed, after hi not yet
            lo = int(np.searchsorted(kn[1:], tb.min() - _REACH * s, side="left"))
            hi = max(int(np.searchsorted(kn[:-1], tb.max() + _REACH * s, side="right")), lo)
            ua = tb[:, None] - kn[None, lo:hi]             # t − t_k
            ub = tb[:, None] - kn[None, lo + 1:hi + 1]     # t − t_{k+1}
            za, zb = ua / s, ub / s
            slope = self._slope[lo:hi]
            for j, order in enumerate(orders):
                if order == 0:
                    psi = (ua * ndtr(za) + s * _phi(za)) - (ub * ndtr(zb) + s * _phi(zb))
                    frac = psi / (kn[lo + 1:hi + 1] - kn[lo:hi])[None, :]
                    val = self._cum[lo] + frac @ self._dx[lo:hi] - self._origin
                elif order == 1:
                    val = (ndtr(za) - ndtr(zb)) @ slope
                elif order == 2:
                    val = ((_phi(za) - _phi(zb)) / s) @ slope
                else:
                    val = ((-za * _phi(za) + zb * _phi(zb)) / (s * s)) @ slope
                out[j][b0:b0 + tb.size] = val
        return [o.reshape(tt.shape + (self.n_dims,)) for o in out]

    def sample(self, rate: float = 500.0, t=None) -> SampledMotion:
        """Position offsets, velocity, acceleration and jerk at ``rate`` Hz over
        ``[0, duration]`` (or at the given times)."""
        if t is None:
            t = sample_times(0.0, self.duration, rate)
        else:
            t = as_array(t, "t", ndim=1)
        pos, vel, acc, jerk = self.evaluate_many(t, (0, 1, 2, 3))
        return SampledMotion(t=t, position=pos, velocity=vel, acceleration=acc, jerk=jerk)

    def __repr__(self) -> str:
        return (f"RecordedPath(n_samples={len(self.knots)}, duration={self.duration:.3f} s, "
                f"smoothing={self.smoothing:g} s)")


def stale_leading_rows(traj, jump: float = STALE_JUMP, window: int = 10) -> int:
    """Number of leading rows of ``traj`` whose joint angles are stale.

    A recorder that reads the joints and the TCP pose separately may write its first rows
    before the joint reading caught up: the joints then jump by a lot from one row to the next
    while the recorded TCP pose does not move. Every row up to the last such jump (more than
    ``jump`` rad on a joint while the position moves less than 1 mm and the orientation, when
    recorded, less than 0.01 rad) within the first ``window`` rows is stale. Recording 1 of the
    thesis has two (the joints 0.27 rad off), recording 2 one (0.42 rad). 0 without joints.
    """
    if traj.joints is None or traj.n_samples < 2:
        return 0
    m = min(window, traj.n_samples - 1)
    dq = np.abs(np.diff(traj.joints[:m + 1], axis=0)).max(axis=1)
    dx = np.linalg.norm(np.diff(traj.position[:m + 1], axis=0), axis=1)
    still = dx < 1e-3
    if traj.orientation is not None:
        q = traj.orientation[:m + 1]
        dot = np.abs(np.sum(q[1:] * q[:-1], axis=1)).clip(0.0, 1.0)
        still &= 2.0 * np.arccos(dot) < 0.01
    jumps = np.flatnonzero((dq > jump) & still)
    return int(jumps[-1]) + 1 if jumps.size else 0


def load_recorded_path(path: str | Path, fmt: str = "auto", rate: float | None = None,
                       trim=None, scale: float = 1.0,
                       smoothing: float = DEFAULT_SMOOTHING) -> RecordedPath:
    """Read a recorded hand/TCP path and build its :class:`RecordedPath`.

    ``fmt`` is ``project`` (a ``t`` column), ``thesis`` (no timestamps: ``rate`` [Hz] required)
    or ``auto`` (by header). Leading stale rows (:func:`stale_leading_rows`) are dropped;
    ``trim = (t0, t1)`` [s, the recording's own clock: ``k / rate`` for a thesis file, the ``t``
    column for a project file] keeps the samples with ``t0 <= t <= t1``; ``scale`` multiplies
    the offsets from the first sample. Raises :class:`CocarryError` (one line naming the problem)
    for a missing file, a non-finite value, a missing rate, a trim out of range or a path with
    fewer than :data:`MIN_SAMPLES` samples. ``meta`` records what was done.
    """
    from .trajectory import detect_format, read_trajectory

    p = Path(path)
    try:
        kind = detect_format(p) if fmt == "auto" else fmt
        if kind == "thesis" and rate is None:
            raise CocarryError("a thesis recording has no timestamps: give its sample rate "
                               "(trajectory.rate, --rate HZ)")
        traj = read_trajectory(p, kind, rate)
    except (FileNotFoundError, IsADirectoryError) as exc:
        raise CocarryError(str(exc)) from None
    t, x = traj.t, traj.position
    if traj.n_samples < MIN_SAMPLES:
        raise CocarryError(f"{p}: too short: {traj.n_samples} samples (need at least "
                           f"{MIN_SAMPLES})")
    stale = stale_leading_rows(traj)
    keep = np.ones(traj.n_samples, bool)
    keep[:stale] = False
    if trim is not None:
        t0, t1 = (float(v) for v in trim)
        span = (float(t[0]), float(t[-1]))
        if not (np.isfinite(t0) and np.isfinite(t1)) or t0 >= t1:
            raise CocarryError(f"{p}: trim: need t0 < t1, got [{t0:g}, {t1:g}]")
        if t0 < span[0] - 1e-9 or t1 > span[1] + 1e-9:
            raise CocarryError(f"{p}: trim [{t0:g}, {t1:g}] s is outside the recording "
                               f"[{span[0]:g}, {span[1]:g}] s")
        keep &= (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    n = int(keep.sum())
    if n < MIN_SAMPLES:
        what = "after trimming" if trim is not None else "after dropping stale rows"
        raise CocarryError(f"{p}: too short: {n} samples {what} (need at least {MIN_SAMPLES})")
    tk, xk = t[keep], x[keep]
    scale = positive(scale, "scale")
    if scale != 1.0:
        xk = xk[0] + (xk - xk[0]) * scale
    step = np.linalg.norm(np.diff(xk, axis=0), axis=1) / np.diff(tk)
    first = int(np.argmax(keep))
    stale_dx = (float(np.linalg.norm(x[:stale] - x[first], axis=1).max()) if stale else 0.0)
    dq = (np.abs(np.diff(traj.joints, axis=0)).max(axis=1) if traj.joints is not None
          else np.zeros(max(traj.n_samples - 1, 1)))
    meta = {"source": str(p), "format": kind, "rate_hz": rate, "stale_rows_dropped": stale,
            "stale_rows_distance": stale_dx,
            "stale_joint_jump": float(dq[:stale].max()) if stale else 0.0,
            "max_joint_step_after": float(dq[stale:].max()) if dq[stale:].size else 0.0,
            "trim": None if trim is None else [float(v) for v in trim], "scale": scale,
            "samples": n, "recording_duration": float(tk[-1] - tk[0]),
            "start_speed": float(step[:3].mean()), "end_speed": float(step[-3:].mean())}
    return RecordedPath(tk, xk, smoothing=smoothing, meta=meta)
