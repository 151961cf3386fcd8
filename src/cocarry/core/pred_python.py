"""``python`` predictors: a Python object called back from compiled code (objmode).

For predictors that exist only in Python (e.g. ``sbl``, or a user's own): the dispatcher calls
the object registered under the id ``p[PY_PARAMS.ix.ref]`` through numba's object mode (about
5 µs per call). The Python side registers the object with :func:`register` and keeps it alive.
"""

from __future__ import annotations

import itertools
import weakref

from numba import objmode

from .jit import jit
from .layout import Layout
from .pred_common import HEADER

__all__ = ["PY_PARAMS", "PY_STATE", "python_reset", "python_step", "register", "unregister"]

PY_PARAMS = Layout("python-predictor.params", base=HEADER, ref=1)
PY_STATE = Layout("python-predictor.state", unused=1)

_OBJECTS: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_IDS = itertools.count(1)
_P = PY_PARAMS.ix


def register(obj) -> int:
    """Register ``obj`` (with ``_reset(x0)`` and ``_callback_step(x, f, out)``, ``out`` the
    :data:`~cocarry.core.pred_common.OUT` array) and return its id. The registry holds a weak
    reference: the owner keeps the object alive while compiled code may call it."""
    ref = next(_IDS)
    _OBJECTS[ref] = obj
    return ref


def unregister(ref: int) -> None:
    """Forget the object registered under ``ref``."""
    _OBJECTS.pop(int(ref), None)


def _reset(ref, x0):
    _OBJECTS[int(ref)]._reset(x0.copy())


def _step(ref, x, f, out):
    _OBJECTS[int(ref)]._callback_step(x.copy(), f.copy(), out)


@jit
def python_reset(p, s, x0):
    ref = p[_P.ref]
    with objmode():
        _reset(ref, x0)


@jit
def python_step(p, s, x, f, out):
    ref = p[_P.ref]
    with objmode():
        _step(ref, x, f, out)
