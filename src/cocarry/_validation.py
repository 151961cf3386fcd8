"""Input validation shared by the whole package.

These helpers turn user input into float arrays of a known shape and raise a
:class:`~cocarry.errors.CocarryError` that names the offending argument when the input is
non-finite, has the wrong shape or is out of range. Use them at every public entry point.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import CocarryError


def as_array(
    value,
    name: str,
    *,
    ndim: int | None = None,
    shape: Sequence[int | None] | None = None,
    finite: bool = True,
    dtype=float,
) -> np.ndarray:
    """Convert ``value`` to a float array and check it.

    Parameters
    ----------
    value:
        Anything ``numpy.asarray`` accepts.
    name:
        Argument name used in error messages.
    ndim:
        Required number of dimensions.
    shape:
        Required shape; ``None`` entries match any length.
    finite:
        Reject NaN and inf.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise CocarryError(f"{name}: cannot be converted to a numeric array ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise CocarryError(f"{name}: expected {ndim}-D array, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise CocarryError(f"{name}: expected shape {want}, got {arr.shape}")
    if finite and arr.size and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise CocarryError(
            f"{name}: contains non-finite values (first at index {tuple(int(i) for i in bad)})"
        )
    return arr


def as_vector(value, name: str, length: int | None = None) -> np.ndarray:
    """A finite 1-D float vector, optionally of a given length."""
    return as_array(value, name, shape=(length,))


def as_samples(value, name: str, n_axes: int | None = None) -> np.ndarray:
    """A finite ``(n_samples, n_axes)`` array; a 1-D input is taken as one axis."""
    arr = as_array(value, name)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise CocarryError(f"{name}: expected (n_samples, n_axes) array, got shape {arr.shape}")
    if n_axes is not None and arr.shape[1] != n_axes:
        raise CocarryError(f"{name}: expected {n_axes} axes (columns), got {arr.shape[1]}")
    return arr


def positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    """A finite positive (or non-negative) scalar."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CocarryError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise CocarryError(f"{name}: must be finite and {bound}, got {value!r}")
    return v


def in_range(value: float, name: str, low: float, high: float) -> float:
    """A finite scalar in the closed interval ``[low, high]``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CocarryError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v) or v < low or v > high:
        raise CocarryError(f"{name}: must be in [{low}, {high}], got {value!r}")
    return v


def same_length(**arrays: np.ndarray) -> int:
    """Check that all arrays have the same first dimension and return it."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}={n}" for k, n in lengths.items())
        raise CocarryError(f"mismatched lengths: {desc}")
    return next(iter(lengths.values())) if lengths else 0
