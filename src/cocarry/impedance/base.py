"""Shared types of the impedance estimators: the estimate, a time track, causal filters."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .._validation import as_samples, positive, same_length
from ..errors import CocarryError

__all__ = ["CausalFilter", "ImpedanceEstimate", "ImpedanceTrack", "check_xf", "check_xf_step"]


@dataclass
class ImpedanceEstimate:
    """Per-axis human impedance, base frame, SI: ``mass`` [kg], ``damping`` [N·s/m],
    ``stiffness`` [N/m], each ``(3,)`` or ``None`` where a method does not estimate it, and the
    standard deviations ``*_std`` (``(3,)`` or ``None``)."""

    mass: np.ndarray | None = None
    damping: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    mass_std: np.ndarray | None = None
    damping_std: np.ndarray | None = None
    stiffness_std: np.ndarray | None = None

    def as_dict(self) -> dict:
        """``{'x': {'mass': .., 'damping': .., 'stiffness': .., '*_std': ..}, 'y': .., 'z': ..}``
        with ``None`` where not estimated (``*_std`` keys only when a std exists)."""
        out = {}
        for j, ax in enumerate("xyz"):
            d = {}
            for name in ("mass", "damping", "stiffness"):
                v = getattr(self, name)
                d[name] = None if v is None or not np.isfinite(v[j]) else float(v[j])
                s = getattr(self, name + "_std")
                if s is not None:
                    d[name + "_std"] = None if not np.isfinite(s[j]) else float(s[j])
            out[ax] = d
        return out


_FIELDS = ("mass", "damping", "stiffness", "mass_std", "damping_std", "stiffness_std")


@dataclass
class ImpedanceTrack:
    """Estimates over time: ``t`` (n,) and per field an ``(n, 3)`` array or ``None``."""

    method: str
    t: np.ndarray
    mass: np.ndarray | None = None
    damping: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    mass_std: np.ndarray | None = None
    damping_std: np.ndarray | None = None
    stiffness_std: np.ndarray | None = None
    final: ImpedanceEstimate | None = None
    info: dict = field(default_factory=dict)

    @classmethod
    def from_steps(cls, method: str, t, estimates: list[ImpedanceEstimate], **kw):
        vals = {}
        for name in _FIELDS:
            first = getattr(estimates[0], name) if estimates else None
            vals[name] = (None if first is None else
                          np.array([getattr(e, name) for e in estimates], float))
        final = estimates[-1] if estimates else None
        return cls(method=method, t=np.asarray(t, float), final=final, **vals, **kw)

    def at(self, time: float) -> ImpedanceEstimate:
        """The estimate at the last sample with ``t <= time``."""
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        if k < 0:
            raise CocarryError(f"time {time} is before the first estimate ({self.t[0]})")
        return ImpedanceEstimate(**{n: (None if getattr(self, n) is None else getattr(self, n)[k])
                                    for n in _FIELDS})


class CausalFilter:
    """A causal IIR filter (second-order sections) applied sample by sample to a vector of
    channels. Hand-written direct form II transposed because ``scipy.signal.sosfilt`` costs
    ~20 µs per call, too much for one sample at 500 Hz; the coefficients come from scipy."""

    def __init__(self, sos, n_channels: int):
        self.sos = np.asarray(sos, float)
        self.n = int(n_channels)
        self.reset()

    def reset(self, value=None) -> None:
        """Zero the state, or set it to the steady state for a constant input ``value``."""
        self.z = np.zeros((len(self.sos), 2, self.n))
        if value is not None:
            zi = signal.sosfilt_zi(self.sos)  # (n_sections, 2) for unit step
            self.z = zi[:, :, None] * np.asarray(value, float)[None, None, :]

    def __call__(self, u) -> np.ndarray:
        y = np.asarray(u, float)
        z = self.z
        for i, (b0, b1, b2, _a0, a1, a2) in enumerate(self.sos):
            zi = z[i]
            out = b0 * y + zi[0]
            zi[0] = b1 * y - a1 * out + zi[1]
            zi[1] = b2 * y - a2 * out
            y = out
        return y


def check_xf(traj, need_force: bool = True, min_samples: int = 16):
    """Validate a :class:`~cocarry.trajectories.Trajectory` for estimation; return
    ``(t, x, f, dt)`` with a uniform sample time."""
    if not hasattr(traj, "position") or not hasattr(traj, "t"):
        raise CocarryError("expected a Trajectory with t, position and force")
    if need_force and traj.force is None:
        raise CocarryError("the trajectory has no force (columns fx, fy, fz are required)")
    t = np.asarray(traj.t, float)
    if len(t) < min_samples:
        raise CocarryError(f"too few samples for estimation: {len(t)} < {min_samples}")
    x = as_samples(traj.position, "position", n_axes=3)
    f = as_samples(traj.force, "force", n_axes=3) if traj.force is not None else None
    same_length(t=t, position=x)
    dts = np.diff(t)
    dt = float(np.median(dts))
    if np.any(np.abs(dts - dt) > 0.01 * dt):
        raise CocarryError("t: estimation needs uniformly sampled data (sample times vary "
                           "by more than 1 %)")
    return t, x, f, dt


def check_xf_step(x, f):
    """Validate one ``(3,)`` position and force sample (cheap)."""
    x = np.asarray(x, float)
    f = np.asarray(f, float)
    if x.shape != (3,) or f.shape != (3,):
        raise CocarryError(f"step: expected x and f of shape (3,), got {x.shape} and {f.shape}")
    # a float sum is finite iff every term is (cheaper than two numpy reductions per cycle)
    xl, fl = x.tolist(), f.tolist()        # Python floats: no numpy overflow warnings
    if not math.isfinite(xl[0] + xl[1] + xl[2] + fl[0] + fl[1] + fl[2]):
        raise CocarryError("step: x and f must be finite")
    return x, f


def check_dt(dt) -> float:
    """A sample time in (0, 0.1] s."""
    dt = positive(dt, "dt")
    if dt > 0.1:
        raise CocarryError(f"dt: {dt} s is too coarse for impedance estimation (max 0.1 s)")
    return dt
