"""The project's one way to compile a hot-loop kernel with numba.

``jit`` is ``numba.njit(cache=True)`` (compiled code kept on disk, so later processes load it
in milliseconds) that falls back to an in-memory compile when numba finds no writable cache
location (a read-only install without a writable home directory): importing cocarry must
never fail because of the cache. ``jit(cache=False)`` is for kernels numba cannot cache (they
call a ctypes function pointer).

Stale caches. numba keys a function's disk cache on its own source file only, but the cached
machine code contains every compiled function it calls: after an edit of a callee in another
module (e.g. the admittance kernel called by the compiled 500 Hz loop) numba would keep loading
the old code. ``jit`` therefore adds to the cache's stamp a hash of the source files of the
modules of the same package (``cocarry``) that the function's module reaches through its
globals (imported modules and compiled functions, transitively), and of the
``JIT_CACHE_KEY`` string such a module may define (the C libraries it binds, their versions),
and the values of those modules' constant globals (numbers, strings, tuples, arrays: numba
freezes them into the code, and one computed from another module's data, such as the compiled
loop's log columns from ``runner.LOG_LAYOUT``, changes with no stamped file changing): editing
any of them, or installing another numpy / MuJoCo, invalidates the cache.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import types

import numba
from numba.core.registry import CPUDispatcher

__all__ = ["entry", "jit"]


@functools.cache
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha1(fh.read()).hexdigest()


def _dependency_files(module_name: str, mods: set[str] | None = None) -> list[str]:
    """Source files of the modules of ``module_name``'s package (``cocarry``) reachable from its
    globals (itself excluded: numba stamps that one already); ``mods``: their names, if known."""
    mods = (_dependency_modules(module_name) if mods is None else mods) - {module_name}
    return sorted(f for f in (getattr(sys.modules[m], "__file__", None) for m in mods) if f)


def _dependency_modules(module_name: str) -> set[str]:
    """Names of the modules of ``module_name``'s package reachable from its globals (imported
    modules and compiled functions, transitively), itself included."""
    root = module_name.split(".")[0]
    seen: set[str] = set()
    todo = [module_name]
    while todo:
        name = todo.pop()
        if name in seen or name not in sys.modules:
            continue
        seen.add(name)
        mod = sys.modules[name]
        for value in list(vars(mod).values()):
            if isinstance(value, types.ModuleType):
                dep = value.__name__
            elif isinstance(value, CPUDispatcher):
                dep = value.py_func.__module__
            elif isinstance(value, numba.types.ExternalFunction):
                dep = _external_owner(value, root)     # a C function bound by a module
                if dep is None:
                    continue
            else:
                continue
            if dep.split(".")[0] == root and dep not in seen:
                todo.append(dep)
    return seen


_OWNERS: dict = {}     # ExternalFunction -> owner module found (import time: ~0.3 s without)


def _external_owner(fn, root: str) -> str | None:
    """The module of package ``root`` with a ``JIT_CACHE_KEY`` that declares the C function
    ``fn`` (a ``numba.types.ExternalFunction``), if any."""
    if fn in _OWNERS:
        return _OWNERS[fn]
    for name, mod in list(sys.modules.items()):
        if name.split(".")[0] == root and hasattr(mod, "JIT_CACHE_KEY") and any(
                v is fn for v in vars(mod).values()):
            _OWNERS[fn] = name
            return name
    return None


_SCALARS = (bool, int, float, complex, str, bytes, type(None))


def _slice_parts(value: slice) -> tuple:
    return (value.start, value.stop, value.step)


def _is_constant(value) -> bool:
    """A global numba would freeze as a compile-time constant (and whose bytes are the same in
    every process: no object reprs with addresses)."""
    import numpy as np

    if isinstance(value, _SCALARS) or isinstance(value, np.generic):
        return True
    if isinstance(value, slice):        # the field slices of a core.layout.Layout
        return all(_is_constant(v) for v in _slice_parts(value))
    if isinstance(value, tuple):        # namedtuples too (a Layout's field table)
        return all(_is_constant(v) for v in value)
    return isinstance(value, np.ndarray) and value.dtype.kind in "biufcSU"


def _constant_bytes(value) -> bytes:
    import numpy as np

    if isinstance(value, np.ndarray):
        return f"{value.dtype.str}{value.shape}".encode() + np.ascontiguousarray(value).tobytes()
    if isinstance(value, slice):
        return b"slice" + _constant_bytes(_slice_parts(value))
    if isinstance(value, tuple):
        fields = getattr(value, "_fields", ())       # a namedtuple: its field names count too
        return (",".join(fields).encode() + b"(" + b",".join(_constant_bytes(v) for v in value)
                + b")")
    return f"{type(value).__name__}:{value!r}".encode()


def _dependency_stamp(module_name: str) -> str:
    import os

    h = hashlib.sha1()
    mods = _dependency_modules(module_name)
    for name in sorted(mods):
        key = getattr(sys.modules[name], "JIT_CACHE_KEY", None)
        if key is not None:         # e.g. the C libraries' versions and symbols (core.mujoco_c)
            h.update(f"{name}={key}".encode())
    for name in sorted(mods):
        # numba freezes global numbers, strings, tuples and arrays into the compiled code; one
        # computed at import from another module's data (e.g. the compiled loop's log columns,
        # from runner.LOG_LAYOUT) changes without any stamped source file changing
        for key, value in sorted(vars(sys.modules[name]).items()):
            if not key.startswith("__") and _is_constant(value):
                h.update(f"{name}.{key}=".encode() + _constant_bytes(value))
    for path in _dependency_files(module_name, mods):
        try:
            st = os.stat(path)
            h.update(path.encode() + _file_digest(path, st.st_mtime_ns, st.st_size).encode())
        except OSError:
            h.update(path.encode())
    return h.hexdigest()


def _stamp_dependencies(disp) -> None:
    """Make ``disp``'s disk cache stale when a module it depends on changes (module
    docstring). numba compares the index's stored stamp with ``_source_stamp`` on load."""
    cache_file = getattr(getattr(disp, "_cache", None), "_cache_file", None)
    if cache_file is None or not hasattr(cache_file, "_source_stamp"):
        return          # another numba layout: caching still works, without this check
    func = getattr(disp, "py_func", None) or disp._pyfunc      # a dispatcher or a cfunc
    cache_file._source_stamp = (cache_file._source_stamp, _dependency_stamp(func.__module__))


def jit(fn=None, *, cache: bool = True):
    """Decorator: compile ``fn`` in nopython mode (see the module docstring)."""
    def wrap(f):
        if cache:
            try:
                disp = numba.njit(cache=True)(f)
            except RuntimeError:        # "cannot cache function ...: no locator available"
                pass
            else:
                _stamp_dependencies(disp)
                return disp
        return numba.njit(cache=False)(f)

    return wrap(fn) if fn is not None else wrap


def entry(fn, *args):
    """The compiled machine-code entry of the jitted ``fn`` for the types of ``args`` (compiled
    or loaded from the cache now if needed), to be called as ``entry(*args)`` with arguments of
    the same types.

    A dispatcher call resolves the types of its arguments every call; for the controller's
    arguments (a namedtuple of eight arrays and a tuple of five first-class functions) that
    costs ~100 µs, 25 times the step's own work, on every cycle of the real robot's loop. The
    entry point skips the resolution and only unboxes the arguments (~13 µs). Passing other
    types to it is undefined: use it only on arrays the caller owns. Without numba
    (``NUMBA_DISABLE_JIT=1``) ``fn`` itself is returned."""
    if not isinstance(fn, CPUDispatcher):
        return fn
    sig = tuple(numba.typeof(a) for a in args)
    cres = fn.overloads.get(sig)
    return cres.entry_point if cres is not None else fn.compile(sig)
