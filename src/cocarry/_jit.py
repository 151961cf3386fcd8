"""The project's one way to compile a hot-loop kernel with numba.

``jit`` is ``numba.njit(cache=True)`` (compiled code kept on disk, so later processes load it
in milliseconds) that falls back to an in-memory compile when numba finds no writable cache
location (a read-only install without a writable home directory): importing cocarry must
never fail because of the cache. ``jit(cache=False)`` is for kernels numba cannot cache (they
call a ctypes function pointer).
"""

from __future__ import annotations

import numba

__all__ = ["jit"]


def jit(fn=None, *, cache: bool = True):
    """Decorator: compile ``fn`` in nopython mode (see the module docstring)."""
    def wrap(f):
        if cache:
            try:
                return numba.njit(cache=True)(f)
            except RuntimeError:        # "cannot cache function ...: no locator available"
                pass
        return numba.njit(cache=False)(f)

    return wrap(fn) if fn is not None else wrap
