"""``python`` estimators: a Python object called back from compiled code (objmode).

For estimators that exist only in Python (``iefd``, ``iefd5``, ``bayes``, or a user's own): the
dispatcher calls the object registered under ``p[PY_PARAMS.ix.ref]`` through numba's object
mode (about 5 µs per call, plus the estimator's own time). The registry holds weak references.
"""

from __future__ import annotations

import itertools
import weakref

from numba import objmode

from .est_common import HEADER
from .jit import jit
from .layout import Layout

__all__ = ["PY_PARAMS", "PY_STATE", "python_reset", "python_step", "register", "unregister"]

PY_PARAMS = Layout("python-estimator.params", base=HEADER, ref=1)
PY_STATE = Layout("python-estimator.state", unused=1)

_OBJECTS: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_IDS = itertools.count(1)
_P = PY_PARAMS.ix


def register(obj) -> int:
    """Register ``obj`` (with ``_reset()`` and ``_callback_step(x, f, out)``, ``out`` the
    :data:`~cocarry.core.est_common.OUT` array) and return its id."""
    ref = next(_IDS)
    _OBJECTS[ref] = obj
    return ref


def unregister(ref: int) -> None:
    """Forget the object registered under ``ref``."""
    _OBJECTS.pop(int(ref), None)


def _reset(ref):
    _OBJECTS[int(ref)]._reset()


def _step(ref, x, f, out):
    _OBJECTS[int(ref)]._callback_step(x.copy(), f.copy(), out)


@jit
def python_reset(p, s):
    ref = p[_P.ref]
    with objmode():
        _reset(ref)


@jit
def python_step(p, s, x, f, out):
    ref = p[_P.ref]
    with objmode():
        _step(ref, x, f, out)
