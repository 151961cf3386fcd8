"""Compiled entry points: the stages the cycle calls through a function pointer.

The cycle (:mod:`.pipeline`, :mod:`.driver`) calls the intention predictor, the impedance
estimator and the admittance through C function pointers of a fixed signature instead of
calling them directly. Two reasons, both about numba's compile time:

* only what a run uses is compiled: a predictor or estimator is compiled (or loaded from the
  disk cache) when an object of its kind is first built, not every kind at every cold start;
* numba compiles every directly called function into its caller, and re-optimises and
  re-generates the code of everything below at every level of the call tree; a call through a
  pointer stops that, so each stage's code is generated once.

A call through the pointer costs a few nanoseconds. Each entry is a ``numba.cfunc`` with one of
the signatures below (arrays as ``(pointer, length)``; ``x``, ``f`` are 3-vectors, ``out`` the
stage's output layout), built on first use by :func:`centry` and cached on disk like the rest of
the core. A Python-only predictor or estimator is a ``ctypes`` callback of the same signature
(:func:`ctypes_entry`), so the compiled cycle calls it back with no change.

The trampolines (:func:`call_pred_step`, ...) let Python call an entry (compiled once for all
entries of a signature).
"""

from __future__ import annotations

import ctypes
import warnings

import numba
import numpy as np
from numba import carray, types
from numba.core import sigutils
from numba.core.ccallback import CFunc
from numba.core.errors import NumbaExperimentalFeatureWarning

from .jit import _stamp_dependencies, jit

__all__ = ["ADM_STEP", "EST_RESET", "EST_STEP", "PRED_RESET", "PRED_STEP", "call_adm_step",
           "call_est_reset", "call_est_step", "call_pred_reset", "call_pred_step", "centry",
           "ctypes_entry", "vec"]

# passing a cfunc to compiled code is numba's "first-class function" feature (experimental in
# numba 0.68, stable in use here: the entries are only called, never created, in compiled code)
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)

_f64p = types.CPointer(types.float64)
_n = types.intp

PRED_STEP = types.void(_f64p, _n, _f64p, _n, _f64p, _f64p, _f64p)
"""``step(p, n_p, s, n_s, x, f, out)`` of a predictor (``out``: :data:`.pred_common.OUT`)."""
PRED_RESET = types.void(_f64p, _n, _f64p, _n, _f64p)
"""``reset(p, n_p, s, n_s, x0)`` of a predictor."""
EST_STEP = types.void(_f64p, _n, _f64p, _n, _f64p, _f64p, _f64p)
"""``step(p, n_p, s, n_s, x, f, out)`` of an estimator (``out``: :data:`.est_common.OUT`)."""
EST_RESET = types.void(_f64p, _n, _f64p, _n)
"""``reset(p, n_p, s, n_s)`` of an estimator."""
ADM_STEP = types.int64(_f64p, _n, _f64p, _n, _f64p, _f64p, _f64p, _f64p, types.float64,
                       _f64p, _f64p)
"""``step(p, n_p, s, n_s, force, torque, p_d, q_d, manipulability, p_out, q_out) -> fault`` of
the admittance (:func:`cocarry.core.admittance.admittance_step`)."""


def centry(sig):
    """Decorator: compile ``fn`` as a C entry point of signature ``sig`` (``numba.cfunc``),
    cached on disk with the dependency stamp of :mod:`.jit`. Use it inside a function that
    builds the entry on first use (so that importing the module compiles nothing). With
    ``NUMBA_DISABLE_JIT=1`` the entry is ``fn`` itself (the callers pass ``array.ctypes``, which
    ``numba.carray`` turns back into arrays in plain Python too)."""
    def wrap(fn):
        if numba.config.DISABLE_JIT:
            return fn
        res = CFunc(fn, sigutils.normalize_signature(sig), locals={}, options={})
        try:
            res.enable_caching()
        except RuntimeError:            # no cache location: compile in memory
            pass
        else:
            _stamp_dependencies(res)
        res.compile()
        return res
    return wrap


# pointers as double* (what compiled code passes, typed like the cfuncs' signatures); in plain
# Python (NUMBA_DISABLE_JIT) the callers pass numpy's array.ctypes, a void*
_C = ctypes.c_void_p if numba.config.DISABLE_JIT else ctypes.POINTER(ctypes.c_double)
_S = ctypes.c_ssize_t
_CTYPES = {
    "pred_step": ctypes.CFUNCTYPE(None, _C, _S, _C, _S, _C, _C, _C),
    "pred_reset": ctypes.CFUNCTYPE(None, _C, _S, _C, _S, _C),
    "est_step": ctypes.CFUNCTYPE(None, _C, _S, _C, _S, _C, _C, _C),
    "est_reset": ctypes.CFUNCTYPE(None, _C, _S, _C, _S),
}


def ctypes_entry(kind: str, fn):
    """A ``ctypes`` callback of the entry signature ``kind`` (``pred_step``, ``pred_reset``,
    ``est_step``, ``est_reset``) calling the Python ``fn`` with the same arguments (pointers and
    lengths; see :func:`cocarry.core.entry.arrays`). Keep the returned object alive while
    compiled code may call it."""
    return _CTYPES[kind](fn)


def arrays(*pairs):
    """numpy views of ``(pointer, length)`` pairs passed to a ``ctypes`` entry."""
    def view(ptr, n):
        if not isinstance(ptr, ctypes._Pointer):        # a void* (an int address)
            ptr = ctypes.cast(ptr, ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(ptr, (int(n),))

    return [view(ptr, n) for ptr, n in pairs]


@jit
def call_pred_step(fn, p, s, x, f, out):
    """Call a predictor's ``step`` entry on arrays."""
    fn(p.ctypes, p.shape[0], s.ctypes, s.shape[0], x.ctypes, f.ctypes, out.ctypes)


@jit
def call_pred_reset(fn, p, s, x0):
    """Call a predictor's ``reset`` entry on arrays."""
    fn(p.ctypes, p.shape[0], s.ctypes, s.shape[0], x0.ctypes)


@jit
def call_est_step(fn, p, s, x, f, out):
    """Call an estimator's ``step`` entry on arrays."""
    fn(p.ctypes, p.shape[0], s.ctypes, s.shape[0], x.ctypes, f.ctypes, out.ctypes)


@jit
def call_est_reset(fn, p, s):
    """Call an estimator's ``reset`` entry on arrays."""
    fn(p.ctypes, p.shape[0], s.ctypes, s.shape[0])


@jit
def call_adm_step(fn, p, s, force, torque, p_d, q_d, manipulability, p_out, q_out):
    """Call the admittance's ``step`` entry on arrays; returns its fault code."""
    return fn(p.ctypes, p.shape[0], s.ctypes, s.shape[0], force.ctypes, torque.ctypes,
              p_d.ctypes, q_d.ctypes, manipulability, p_out.ctypes, q_out.ctypes)


@jit
def vec(ptr, n):
    """The float64 array of length ``n`` at ``ptr`` (inside an entry: its array arguments)."""
    return carray(ptr, (n,), np.float64)
