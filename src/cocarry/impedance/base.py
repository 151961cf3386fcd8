"""Shared types of the impedance estimators: the online contract, the estimate, a time track,
causal filters.

An online estimator is a thin Python object over a compiled core estimator
(:mod:`cocarry.core.estimator`): its ``__init__`` validates the settings and builds two float64
arrays, parameters ``_p`` and state ``_s``; :meth:`OnlineEstimator.reset` /
:meth:`~OnlineEstimator.step` check the input and call the core. The pipeline hands the same
arrays to the compiled 500 Hz cycle. An estimator with no compiled form (``iefd``, ``bayes``)
implements ``_reset()`` and ``_step(x, f) -> ImpedanceEstimate`` in Python; the compiled cycle
then calls it back through ``ctypes`` callbacks of the entry signatures (``python`` kind,
:mod:`cocarry.core.entry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .._validation import as_samples, positive, same_length
from ..core import entry
from ..core.est_common import HEADER, KIND, OUT
from ..core.estimator import entries
from ..core.filt import sos_start, sos_step
from ..core.layout import Layout
from ..errors import CocarryError

__all__ = ["CausalFilter", "ConstantImpedance", "ImpedanceEstimate", "ImpedanceTrack",
           "OnlineEstimator", "check_xf", "check_xf_step"]

_O = OUT.ix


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
    """A causal IIR filter (second-order sections ``sos``, rows ``[b0, b1, b2, 1, a1, a2]``)
    applied sample by sample to a vector of ``n_channels`` channels: the core's
    :func:`~cocarry.core.filt.sos_step` (``scipy.signal.sosfilt`` costs ~20 µs per call, too much
    for one sample at 500 Hz; the coefficients come from scipy)."""

    def __init__(self, sos, n_channels: int):
        sos = np.array(sos, dtype=float, ndmin=2)
        if sos.ndim != 2 or sos.shape[1] != 6 or len(sos) == 0 or not np.all(np.isfinite(sos)):
            raise CocarryError(f"sos: expected finite second-order sections of shape (n, 6), "
                               f"got {sos.shape}")
        if np.any(sos[:, 3] != 1.0):
            raise CocarryError("sos: every section needs a0 = 1 (scipy.signal.butter(..., "
                               "output='sos') designs them so)")
        if isinstance(n_channels, bool) or int(n_channels) != n_channels or n_channels < 1:
            raise CocarryError(f"n_channels: must be an integer >= 1, got {n_channels!r}")
        self.sos = sos
        self.n = int(n_channels)
        self._zi = np.ascontiguousarray(signal.sosfilt_zi(sos))
        self.reset()

    def reset(self, value=None) -> None:
        """Zero the state, or set it to the steady state for a constant input ``value``."""
        self.z = np.zeros((len(self.sos), 2, self.n))
        if value is not None:
            sos_start(self._zi, self._channels(value), self.z)

    def _channels(self, u) -> np.ndarray:
        u = np.array(u, dtype=float)
        if u.shape != (self.n,):
            raise CocarryError(f"filter input: expected shape ({self.n},), got {u.shape}")
        return u

    def __call__(self, u) -> np.ndarray:
        y = self._channels(u)
        sos_step(self.sos, self.z, y, y)
        return y


def check_xf(traj, need_force: bool = True, min_samples: int = 16):
    """Validate a :class:`~cocarry.trajectories.Trajectory` for estimation; return
    ``(t, x, f, dt)`` with a uniform sample time."""
    if not hasattr(traj, "position") or not hasattr(traj, "t"):
        raise CocarryError("expected a Trajectory with t, position and force")
    # a SampledMotion (minimum-jerk samples) has no force attribute at all: positions only
    force = getattr(traj, "force", None)
    if need_force and force is None:
        raise CocarryError("the trajectory has no force (columns fx, fy, fz are required)")
    t = np.asarray(traj.t, float)
    if len(t) < min_samples:
        raise CocarryError(f"too few samples for estimation: {len(t)} < {min_samples}")
    x = as_samples(traj.position, "position", n_axes=3)
    f = as_samples(force, "force", n_axes=3) if force is not None else None
    same_length(t=t, position=x)
    dts = np.diff(t)
    dt = float(np.median(dts))
    if np.any(np.abs(dts - dt) > 0.01 * dt):
        raise CocarryError("t: estimation needs uniformly sampled data (sample times vary "
                           "by more than 1 %)")
    return t, x, f, dt


def check_xf_step(x, f):
    """Validate one ``(3,)`` position and force sample (cheap)."""
    try:
        x = np.asarray(x, float)
        f = np.asarray(f, float)
    except (TypeError, ValueError):
        raise CocarryError(f"step: x and f must be (3,) numbers, got {x!r} and {f!r}") from None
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


class OnlineEstimator:
    """Base class of the online estimators (see the module docstring).

    Compiled estimators call :meth:`_build` at the end of ``__init__``; Python-only ones
    implement ``_reset()`` and ``_step(x, f) -> ImpedanceEstimate``.
    """

    name = "base"

    def __init__(self, dt: float):
        self.dt = check_dt(dt)
        self._out = np.zeros(OUT.size)
        self._compiled = False
        self._p = _PY_PARAMS.new(kind=KIND["python"], dt=self.dt)
        self._s = _PY_STATE.new()
        self._entries = None

    def _python_entries(self):
        """``ctypes`` callbacks of the entry signatures calling this object (kept alive here)."""
        def step(p, n_p, s, n_s, x, f, out):
            xa, fa, oa = entry.arrays((x, 3), (f, 3), (out, OUT.size))
            self._callback_step(xa.copy(), fa.copy(), oa)

        def reset(p, n_p, s, n_s):
            self._callback_reset()

        return entry.ctypes_entry("est_step", step), entry.ctypes_entry("est_reset", reset)

    @property
    def core_entries(self):
        """``(step, reset)``: the C entry points the compiled cycle calls."""
        if self._entries is None:
            self._entries = self._python_entries()
        return self._entries

    def _build(self, kind: str, params, state, **values) -> None:
        """Make the core arrays (``params`` extends :data:`~cocarry.core.est_common.HEADER`);
        ``values``: fields of either layout by name (dynamic fields take their shape)."""
        pv = {k: v for k, v in values.items() if k in params.shapes}
        sv = {k: v for k, v in values.items() if k in state.shapes}
        unknown = set(values) - set(pv) - set(sv)
        if unknown:
            raise CocarryError(f"{self.name}: no core field {sorted(unknown)}")
        self._p = params.new(kind=KIND[kind], dt=self.dt, **pv)
        self._s = state.new(**sv)
        self._entries = entries(kind)
        self._compiled = True

    @property
    def core_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(params, state)``: the arrays the compiled cycle steps (shared with this object)."""
        return self._p, self._s

    def reset(self) -> None:
        """Forget everything (start of a run)."""
        self._out[:] = 0.0
        if self._compiled:
            entry.call_est_reset(self._entries[1], self._p, self._s)
        else:
            self._reset()

    def step(self, x, f) -> ImpedanceEstimate | None:
        """One sample: position ``x`` (3,) [m], force ``f`` (3,) [N] → the estimate (``None``
        for an estimator that gives none, ``constant``)."""
        x, f = check_xf_step(x, f)
        if not self._compiled:
            return self._step(x, f)
        self._out[:] = 0.0
        entry.call_est_step(self._entries[0], self._p, self._s, np.array(x, float),
                            np.array(f, float), self._out)
        return estimate_from_out(self._out)

    def _callback_step(self, x, f, out) -> None:
        """One step of a Python-only estimator into the core's output array (what the compiled
        cycle calls back)."""
        write_estimate(self._step(x, f), out)

    def _callback_reset(self) -> None:
        """The reset of a Python-only estimator that the compiled cycle calls back."""
        self._reset()

    def _reset(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def _step(self, x, f) -> ImpedanceEstimate | None:  # pragma: no cover - interface
        raise NotImplementedError


def estimate_from_out(out: np.ndarray) -> ImpedanceEstimate | None:
    """The :class:`ImpedanceEstimate` of a core output array (``None`` when not valid)."""
    if out[_O.valid] == 0.0:
        return None
    std = out[_O.has_std] != 0.0
    return ImpedanceEstimate(
        mass=out[_O.mass].copy(), damping=out[_O.damping].copy(),
        stiffness=out[_O.stiffness].copy(),
        mass_std=out[_O.mass_std].copy() if std else None,
        damping_std=out[_O.damping_std].copy() if std else None,
        stiffness_std=out[_O.stiffness_std].copy() if std else None)


def write_estimate(est: ImpedanceEstimate | None, out: np.ndarray) -> None:
    """Write an :class:`ImpedanceEstimate` into a core output array (a missing field is NaN; an
    estimate without mass, damping or stiffness cannot drive the admittance: not valid)."""
    out[:] = 0.0
    if est is None or est.mass is None or est.damping is None or est.stiffness is None:
        return
    out[_O.valid] = 1.0
    out[_O.mass], out[_O.damping], out[_O.stiffness] = est.mass, est.damping, est.stiffness
    if est.mass_std is not None and est.damping_std is not None \
            and est.stiffness_std is not None:
        out[_O.has_std] = 1.0
        out[_O.mass_std] = est.mass_std
        out[_O.damping_std] = est.damping_std
        out[_O.stiffness_std] = est.stiffness_std


class ConstantImpedance(OnlineEstimator):
    """The ``constant`` estimator: no estimate, the controller keeps its admittance values."""

    name = "constant"

    def __init__(self, dt: float = 0.002):
        super().__init__(dt)
        self._build("constant", HEADER, _PY_STATE)


_PY_PARAMS = Layout("python-estimator.params", base=HEADER)
_PY_STATE = Layout("python-estimator.state", unused=1)
