"""Shared machinery of the online predictors: the contract, input checks, a ring buffer."""

from __future__ import annotations

import math

import numpy as np

from .. import DEFAULT_DT
from .._validation import as_samples, positive, same_length
from ..errors import CocarryError

__all__ = ["OnlinePredictor", "Ring", "check_horizon", "check_pair"]


def check_horizon(horizon, name: str = "horizon") -> int:
    """A horizon (or other sample count, named ``name`` in errors) in samples: an integer >= 1."""
    try:
        h = int(horizon)
    except (TypeError, ValueError):
        raise CocarryError(
            f"{name}: expected an integer number of samples, got {horizon!r}") from None
    if h != horizon or h < 1:
        raise CocarryError(f"{name}: must be an integer >= 1 (samples), got {horizon!r}")
    return h


def check_pair(position, force, n_axes: int | None = 3) -> tuple[np.ndarray, np.ndarray]:
    """Validate a ``(n, 3)`` position [m] and force [N] of the same length (NaN/inf rejected)."""
    pos = as_samples(position, "position", n_axes=n_axes)
    frc = as_samples(force, "force", n_axes=pos.shape[1])
    same_length(position=pos, force=frc)
    return pos, frc


def _vec3(value, name: str) -> np.ndarray:
    # a private writable float64 copy: predictors may keep it, and compiled kernels get one
    # array type (a read-only or strided view would compile a new specialisation)
    arr = np.array(value, dtype=float)
    if arr.shape != (3,):
        raise CocarryError(f"{name}: expected shape (3,), got {arr.shape}")
    # one float sum instead of np.isfinite(...).all(): it is finite iff every element is
    # (or the sum overflows, which is a fault too); Python floats, so inf - inf or an overflow
    # gives nan/inf without a numpy warning; ~1 us instead of ~3 us, twice a cycle
    a0, a1, a2 = arr.tolist()
    if not math.isfinite(a0 + a1 + a2):
        raise CocarryError(f"{name}: contains non-finite values {arr.tolist()}")
    return arr


class Ring:
    """Fixed-size history of ``(3,)`` samples; ``last(k)`` is the sample ``k`` steps back.

    Written by hand because it is the whole per-sample cost of several predictors: one row
    write and an index increment, no allocation (``collections.deque`` of arrays would allocate).
    """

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

    Subclasses implement ``_reset(x0)`` and ``_step(x, f) -> (3,)``; this class checks the input
    (shapes ``(3,)``, finite values) and offers :meth:`predict_batch`.

    Attributes
    ----------
    name: method name as used by :func:`cocarry.intention.make_predictor`.
    horizon: samples ahead.
    dt: sample time [s].
    """

    name = "base"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT):
        self.horizon = check_horizon(horizon)
        self.dt = positive(dt, "dt")
        self._started = False

    def reset(self, x0) -> None:
        """Start a new run at position ``x0`` (``(3,)``, base frame, at rest)."""
        x0 = _vec3(x0, "x0")
        self._reset(x0)
        self._started = True

    def step(self, x, f) -> np.ndarray:
        """Measured position ``x`` (3,) [m] and human force ``f`` (3,) [N] at sample t →
        predicted position at t + ``horizon``, (3,) [m]."""
        x = _vec3(x, "x")
        f = _vec3(f, "f")
        if not self._started:
            self.reset(x)
        return self._step(x, f)

    def predict_batch(self, position, force) -> np.ndarray:
        """Run over a whole recording: row t of the result is x̂(t + H | t), ``(n, 3)``."""
        pos, frc = check_pair(position, force)
        self.reset(pos[0])
        out = np.empty_like(pos)
        for k in range(pos.shape[0]):
            out[k] = self._step(pos[k], frc[k])
        return out

    # subclass hooks ------------------------------------------------------
    def _reset(self, x0: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def _step(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, horizon={self.horizon}, dt={self.dt})"
