"""Argument parsing helpers shared by the sub-commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CocarryError


def parse_vector(text: str, name: str, length: int | None = None) -> np.ndarray:
    """Parse ``"x,y,z"`` into a float vector, naming ``name`` in the error."""
    try:
        vals = [float(v) for v in str(text).split(",") if v.strip() != ""]
    except ValueError:
        raise CocarryError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    arr = np.array(vals)
    if arr.size == 0:
        raise CocarryError(f"{name}: empty")
    if not np.all(np.isfinite(arr)):
        raise CocarryError(f"{name}: contains non-finite values: {text!r}")
    if length is not None and arr.size != length:
        raise CocarryError(f"{name}: expected {length} values, got {arr.size} in {text!r}")
    return arr


def parse_matrix(text: str, name: str) -> np.ndarray:
    """Parse ``"x,y,z;x,y,z;..."`` into a ``(rows, cols)`` array."""
    rows = [r for r in str(text).split(";") if r.strip() != ""]
    if not rows:
        raise CocarryError(f"{name}: empty")
    parsed = [parse_vector(r, f"{name} row {i + 1}") for i, r in enumerate(rows)]
    widths = {len(r) for r in parsed}
    if len(widths) != 1:
        raise CocarryError(f"{name}: rows have different lengths {sorted(widths)}")
    return np.vstack(parsed)


def write_json(path: str | Path, payload: dict) -> Path:
    """Write ``payload`` as indented, strict JSON, atomically (:func:`cocarry.outputs.write_json`:
    non-finite numbers become ``null``, listed under ``"non_finite"``)."""
    from ..outputs import write_json as _write

    return _write(path, payload)
