"""Shared machinery of the online predictors: the contract, input checks, a ring buffer.

A predictor is a thin Python object over a compiled core predictor (:mod:`cocarry.core.predictor`):
its ``__init__`` validates the settings and builds two float64 arrays, parameters ``_p`` and
state ``_s`` (layouts in the ``cocarry.core.pred_*`` modules), and takes its kind's C entry
points ``(step, reset)`` (:mod:`cocarry.core.entry`); :meth:`OnlinePredictor.reset` /
:meth:`~OnlinePredictor.step` check the input and call them. The pipeline hands the same arrays
and entries to the compiled 500 Hz cycle, so the object and the loop share one state.

A predictor with no compiled form (e.g. ``sbl``) implements ``_reset(x0)`` and ``_step(x, f)``
in Python instead; its entries are ``ctypes`` callbacks of the same signature, so the compiled
cycle calls it back (``python`` kind).
"""

from __future__ import annotations

import math

import numpy as np

from .. import DEFAULT_DT
from .._validation import as_samples, positive, same_length
from ..core import entry
from ..core.layout import Layout
from ..core.pred_common import HEADER, KIND, OUT
from ..core.predictor import entries, predictor_run
from ..errors import CocarryError

__all__ = ["OnlinePredictor", "Ring", "check_horizon", "check_pair", "guard_fields", "warm_up"]

_X_HAT, _VEL, _ACC = OUT.ix.x_hat, OUT.ix.velocity, OUT.ix.acceleration


def check_horizon(horizon, name: str = "horizon", low: int = 1) -> int:
    """A horizon (or other sample count, named ``name`` in errors) in samples: an integer >=
    ``low``."""
    try:
        h = int(horizon)
    except (TypeError, ValueError):
        raise CocarryError(
            f"{name}: expected an integer number of samples, got {horizon!r}") from None
    if isinstance(horizon, bool) or h != horizon or h < low:
        raise CocarryError(f"{name}: must be an integer >= {low} (samples), got {horizon!r}")
    return h


def guard_fields(guard, guard_memory, horizon: int, dt: float) -> dict:
    """The core fields of the cv fallback (:func:`cocarry.core.pred_common.guard_apply`):
    ``guard`` on/off, ``guard_memory`` [s] the time constant of the forgotten errors."""
    from ..core.pred_common import guard_size

    if not isinstance(guard, (bool, np.bool_)):
        raise CocarryError(f"guard: must be true or false, got {guard!r}")
    mem = positive(guard_memory, "guard_memory")
    return {"guard": float(guard), "guard_lam": math.exp(-dt / mem),
            "gring": (guard_size(horizon),)}


def check_pair(position, force, n_axes: int | None = 3) -> tuple[np.ndarray, np.ndarray]:
    """Validate a ``(n, 3)`` position [m] and force [N] of the same length (NaN/inf rejected)."""
    pos = as_samples(position, "position", n_axes=n_axes)
    frc = as_samples(force, "force", n_axes=pos.shape[1])
    same_length(position=pos, force=frc)
    return pos, frc


def _vec3(value, name: str) -> np.ndarray:
    # a private writable float64 copy: predictors may keep it, and compiled code gets one
    # array type (a read-only or strided view would compile a new specialisation)
    arr = np.array(value, dtype=float)
    if arr.shape != (3,):
        raise CocarryError(f"{name}: expected shape (3,), got {arr.shape}")
    # one float sum instead of np.isfinite(...).all(): finite iff every element is (or the sum
    # overflows, which is a fault too)
    a0, a1, a2 = arr.tolist()
    if not math.isfinite(a0 + a1 + a2):
        raise CocarryError(f"{name}: contains non-finite values {arr.tolist()}")
    return arr


class Ring:
    """Fixed-size history of ``(3,)`` samples for predictors written in Python;
    ``last(k)`` is the sample ``k`` steps back (one row write per sample, no allocation)."""

    def __init__(self, size: int, fill: np.ndarray):
        self.size = int(size)
        self.buf = np.tile(np.asarray(fill, dtype=float), (self.size, 1))
        self.i = self.size - 1  # index of the newest sample

    def push(self, value: np.ndarray) -> None:
        self.i = (self.i + 1) % self.size
        self.buf[self.i] = value

    def last(self, k: int = 0) -> np.ndarray:
        """The sample ``k`` steps before the newest (``k < size``)."""
        return self.buf[(self.i - k) % self.size]

    def ordered(self) -> np.ndarray:
        """All samples, oldest first, ``(size, 3)``."""
        return np.roll(self.buf, -(self.i + 1), axis=0)


class OnlinePredictor:
    """Base class: predicts the position ``horizon`` samples ahead from position and force.

    Compiled predictors call :meth:`_build` at the end of ``__init__`` with their layouts and
    values; Python-only ones implement ``_reset(x0)`` and ``_step(x, f) -> (3,)`` (they report
    no rates). This class checks the input (shapes ``(3,)``, finite values) and offers
    :meth:`predict_batch`.

    Attributes
    ----------
    name: method name as used by :func:`cocarry.intention.make_predictor`.
    horizon: samples ahead.
    dt: sample time [s].
    reports_rates: whether :attr:`velocity` / :attr:`acceleration` (the predictor's estimate of
        the intended motion now) are meaningful.
    """

    name = "base"
    reports_rates = False
    min_horizon = 1
    """The smallest horizon [samples] the predictor accepts."""

    def __init__(self, horizon: int, dt: float = DEFAULT_DT):
        self.horizon = check_horizon(horizon, low=self.min_horizon)
        self.dt = positive(dt, "dt")
        self._started = False
        self._out = np.zeros(OUT.size)
        self._compiled = False
        # Python-only predictors: the core calls this object back (replaced by _build)
        self._p = _PY_PARAMS.new(kind=KIND["python"], horizon=self.horizon, dt=self.dt)
        self._s = _PY_STATE.new()
        self._entries = None

    def _python_entries(self):
        """``ctypes`` callbacks of the entry signatures calling this object (kept alive here)."""
        def step(p, n_p, s, n_s, x, f, out):
            xa, fa, oa = entry.arrays((x, 3), (f, 3), (out, OUT.size))
            self._callback_step(xa.copy(), fa.copy(), oa)

        def reset(p, n_p, s, n_s, x0):
            self._callback_reset(entry.arrays((x0, 3))[0].copy())

        return entry.ctypes_entry("pred_step", step), entry.ctypes_entry("pred_reset", reset)

    @property
    def core_entries(self):
        """``(step, reset)``: the C entry points the compiled cycle calls."""
        if self._entries is None:
            self._entries = self._python_entries()
        return self._entries

    def _build(self, kind: str, params, state, **values) -> None:
        """Make the core arrays: ``params`` / ``state`` layouts (``params`` extends
        :data:`~cocarry.core.pred_common.HEADER`), ``values`` the fields to fill (a field of
        either layout by name; dynamic fields take their shape)."""
        pv = {k: v for k, v in values.items() if k in params.shapes}
        sv = {k: v for k, v in values.items() if k in state.shapes}
        unknown = set(values) - set(pv) - set(sv)
        if unknown:
            raise CocarryError(f"{self.name}: no core field {sorted(unknown)}")
        self._p = params.new(kind=KIND[kind], horizon=self.horizon, dt=self.dt, **pv)
        self._s = state.new(**sv)
        self._entries = entries(kind)
        self._compiled = True

    @property
    def core_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(params, state)``: the arrays the compiled cycle steps (shared with this object)."""
        return self._p, self._s

    @property
    def velocity(self) -> np.ndarray:
        """The intended velocity now [m/s] (``reports_rates`` predictors), else zeros."""
        return self._out[_VEL].copy()

    @velocity.setter
    def velocity(self, value) -> None:      # Python-only predictors that report rates
        self._out[_VEL] = value

    @property
    def acceleration(self) -> np.ndarray:
        """The intended acceleration now [m/s²] (``reports_rates`` predictors), else zeros."""
        return self._out[_ACC].copy()

    @acceleration.setter
    def acceleration(self, value) -> None:
        self._out[_ACC] = value

    def reset(self, x0) -> None:
        """Start a new run at position ``x0`` (``(3,)``, base frame, at rest)."""
        x0 = _vec3(x0, "x0")
        self._out[:] = 0.0
        if self._compiled:
            entry.call_pred_reset(self._entries[1], self._p, self._s, x0)
        else:
            self._reset(x0)
        self._started = True

    def step(self, x, f) -> np.ndarray:
        """Measured position ``x`` (3,) [m] and human force ``f`` (3,) [N] at sample t →
        predicted position at t + ``horizon``, (3,) [m]."""
        x = _vec3(x, "x")
        f = _vec3(f, "f")
        if not self._started:
            self.reset(x)
        self._out[:] = 0.0
        if self._compiled:
            entry.call_pred_step(self._entries[0], self._p, self._s, x, f, self._out)
        else:
            self._callback_step(x, f, self._out)
        return self._out[_X_HAT].copy()

    def predict_batch(self, position, force) -> np.ndarray:
        """Run over a whole recording: row t of the result is x̂(t + H | t), ``(n, 3)``."""
        pos, frc = check_pair(position, force)
        self.reset(pos[0])
        if self._compiled:
            out = np.empty((pos.shape[0], OUT.size))
            predictor_run(self._entries[0], self._p, self._s, np.ascontiguousarray(pos),
                          np.ascontiguousarray(frc), out)
            self._out[:] = out[-1] if len(out) else 0.0
            return out[:, _X_HAT].copy()
        out = np.empty_like(pos)
        for k in range(pos.shape[0]):
            self._callback_step(pos[k], frc[k], self._out)
            out[k] = self._out[_X_HAT]
        return out

    def _callback_step(self, x, f, out) -> None:
        """One step of a Python-only predictor into the core's output array (also what the
        compiled cycle calls back)."""
        xh = self._step(x, f)
        if out is not self._out and self.reports_rates:
            out[_VEL], out[_ACC] = self._out[_VEL], self._out[_ACC]
            out[OUT.ix.rates] = 1.0
        out[_X_HAT] = xh

    def _callback_reset(self, x0) -> None:
        """The reset of a Python-only predictor that the compiled cycle calls back."""
        self._reset(x0)

    # subclass hooks (Python-only predictors) ----------------------------------------
    def _reset(self, x0: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def _step(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, horizon={self.horizon}, dt={self.dt})"


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the calls of a predictor's entry points from
    Python (the trampolines of :mod:`cocarry.core.entry`), now, not in a timed cycle. A kind's
    own entries compile when its first object is built."""
    step, reset = entries("hold")
    p = HEADER.new(kind=KIND["hold"], horizon=1, dt=DEFAULT_DT)
    s, z = np.zeros(1), np.zeros(3)
    entry.call_pred_reset(reset, p, s, z)
    entry.call_pred_step(step, p, s, z, z, np.zeros(OUT.size))


_PY_PARAMS = Layout("python-predictor.params", base=HEADER)
_PY_STATE = Layout("python-predictor.state", unused=1)
