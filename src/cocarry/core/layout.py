"""Named fields of flat float64 arrays: the one declaration of every stage's parameters and state.

Each stage of the core keeps its parameters and its state in plain float64 arrays (compiled code
takes arrays, not Python objects). The fields of such an array are declared once, here, with a
:class:`Layout`::

    STATE = Layout("admittance.state", dp=3, dv=3, q_cd=4, t=1, M=(3, 3), hist=dynamic(2))
    S = STATE.ix          # a namedtuple: S.dp == slice(0, 3), S.t == 10, S.M == slice(11, 20)

Compiled code indexes with the table (``s[S.dp]`` is the ``(3,)`` view, ``s[S.t]`` the scalar,
``s[S.M].reshape((3, 3))`` the matrix); numba freezes the namedtuple as a compile-time constant,
so a field access costs what a hand-numbered index would, without hand-numbered indices.
Integers (counters, flags, codes) are stored as floats (exact up to 2**53).

Sizes that depend on settings (an ARX window of ``n`` samples, a filter with ``k`` sections) are
*dynamic* fields: ``hist=dynamic(2)`` reserves a small header (start, then the shape) in the fixed
part, filled by :meth:`Layout.new` (``STATE.new(hist=(n, 3))``) with the field placed after the
fixed part; compiled code reads it with :func:`dyn2` (``h = dyn2(s, S.hist)``, ``(n, 3)``),
:func:`dyn1` or :func:`dyn3`.

Python code (the thin classes that own the arrays) reads and writes fields by name with
:meth:`Layout.view` / :meth:`Layout.get` / :meth:`Layout.set`.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from .jit import jit

__all__ = ["Layout", "dynamic", "dyn1", "dyn2", "dyn3"]


@dataclass(frozen=True)
class _Dynamic:
    ndim: int


def dynamic(ndim: int) -> _Dynamic:
    """A field whose shape (``ndim`` dimensions) is given when the array is made."""
    if ndim not in (1, 2, 3):
        raise ValueError(f"dynamic: ndim must be 1, 2 or 3, got {ndim}")
    return _Dynamic(int(ndim))


class Layout:
    """The fields of one flat float64 array (see the module docstring).

    Parameters
    ----------
    name: shown in error messages (``"admittance.state"``).
    base: a layout whose fields come first (e.g. the header every predictor shares).
    fields: ``name=1`` a scalar, ``name=n`` a vector of ``n``, ``name=(r, c)`` a fixed matrix
        (flat in the array, row-major), ``name=dynamic(k)`` a ``k``-dimensional field sized by
        :meth:`new`. Declaration order is array order.
    """

    def __init__(self, name: str, base: Layout | None = None, **fields):
        self.name = name
        self.shapes: dict[str, tuple[int, ...] | _Dynamic] = {}
        self.offsets: dict[str, int] = {}
        specs = dict(base.shapes) if base is not None else {}
        clash = set(specs) & set(fields)
        if clash:
            raise ValueError(f"{name}: fields {sorted(clash)} already in the base layout")
        specs.update(fields)
        at = 0
        entries = {}
        for key, spec in specs.items():
            if isinstance(spec, _Dynamic):
                shape = spec
                width = 1 + spec.ndim            # header: start, then the shape
                entries[key] = at
            else:
                shape = (int(spec),) if np.ndim(spec) == 0 else tuple(int(v) for v in spec)
                if not shape or any(v < 1 for v in shape):
                    raise ValueError(f"{name}.{key}: bad shape {spec!r}")
                width = int(np.prod(shape))
                entries[key] = at if shape == (1,) else slice(at, at + width)
            self.shapes[key] = shape
            self.offsets[key] = at
            at += width
        self.size = at
        """Length of the fixed part (dynamic fields follow it)."""
        self.ix = namedtuple(_ident(name), list(specs))(**entries)
        """The field table for compiled code: ints (scalars, dynamic headers) and slices."""

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, size={self.size}, fields={list(self.shapes)})"

    # ------------------------------------------------------------------ arrays
    def new(self, **values) -> np.ndarray:
        """A zeroed array of this layout. ``values``: the shape of every dynamic field (a
        tuple), and initial values of any fixed field (broadcast to its shape)."""
        dyn = {k: s for k, s in self.shapes.items() if isinstance(s, _Dynamic)}
        missing = sorted(set(dyn) - set(values))
        if missing:
            raise ValueError(f"{self.name}: give the shape of the dynamic fields {missing}")
        unknown = sorted(set(values) - set(self.shapes))
        if unknown:
            raise ValueError(f"{self.name}: unknown fields {unknown}")
        total = self.size
        placed = {}
        for key, spec in dyn.items():
            shape = tuple(int(v) for v in np.atleast_1d(values[key]))
            if len(shape) != spec.ndim or any(v < 0 for v in shape):
                raise ValueError(f"{self.name}.{key}: expected a {spec.ndim}-D shape, got "
                                 f"{values[key]!r}")
            placed[key] = (total, shape)
            total += int(np.prod(shape))
        a = np.zeros(total)
        for key, (start, shape) in placed.items():
            h = self.offsets[key]
            a[h] = start
            a[h + 1:h + 1 + len(shape)] = shape
        for key, val in values.items():
            if key not in dyn:
                self.set(a, key, val)
        return a

    def _check(self, a: np.ndarray) -> None:
        if a.dtype != np.float64 or a.ndim != 1 or a.shape[0] < self.size:
            raise ValueError(f"{self.name}: expected a float64 array of at least {self.size} "
                             f"values, got {a.dtype} {a.shape}")

    def view(self, a: np.ndarray, key: str) -> np.ndarray:
        """The field ``key`` of array ``a`` as a numpy view of its shape (a scalar field is a
        ``(1,)`` view)."""
        self._check(a)
        shape = self.shapes[key]
        at = self.offsets[key]
        if isinstance(shape, _Dynamic):
            start = int(a[at])
            dims = tuple(int(v) for v in a[at + 1:at + 1 + shape.ndim])
            return a[start:start + int(np.prod(dims))].reshape(dims)
        n = int(np.prod(shape))
        return a[at:at + n].reshape(shape)

    def get(self, a: np.ndarray, key: str):
        """A copy of field ``key`` (a float for a scalar field)."""
        v = self.view(a, key)
        return float(v[0]) if self.shapes[key] == (1,) else v.copy()

    def set(self, a: np.ndarray, key: str, value) -> None:
        """Write ``value`` (broadcast to the field's shape) into field ``key`` of ``a``."""
        v = self.view(a, key)
        v[...] = np.broadcast_to(np.asarray(value, dtype=float), v.shape)


def _ident(name: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in name)
    return out if out[:1].isalpha() else "L_" + out


@jit
def dyn1(a, h):
    """The 1-D dynamic field whose header is at ``a[h]``."""
    start = int(a[h])
    return a[start:start + int(a[h + 1])]


@jit
def dyn2(a, h):
    """The 2-D dynamic field whose header is at ``a[h]`` (a C-ordered view)."""
    start, r, c = int(a[h]), int(a[h + 1]), int(a[h + 2])
    return a[start:start + r * c].reshape((r, c))


@jit
def dyn3(a, h):
    """The 3-D dynamic field whose header is at ``a[h]`` (a C-ordered view)."""
    start, r, c, d = int(a[h]), int(a[h + 1]), int(a[h + 2]), int(a[h + 3])
    return a[start:start + r * c * d].reshape((r, c, d))
