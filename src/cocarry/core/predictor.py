"""The one entry point of every intention predictor in the core (a switch on ``kind``).

``predictor_reset(p, s, x0)`` starts a run at position ``x0`` (3,); ``predictor_step(p, s, x, f,
out)`` consumes the TCP position ``x`` (3,) [m] and the human force ``f`` (3,) [N] (base frame)
of one sample and writes :data:`~cocarry.core.pred_common.OUT` into ``out``;
``predictor_run(p, s, X, F, out)`` steps over whole ``(n, 3)`` recordings (row ``k`` of ``out``:
the prediction made at sample ``k``). Inputs are finite (the callers check).
"""

from __future__ import annotations

import numpy as np

from . import pred_basic as basic
from . import pred_python as py
from .jit import jit
from .pred_common import HEADER, KIND, OUT

__all__ = ["predictor_reset", "predictor_run", "predictor_step"]

_H = HEADER.ix
_O = OUT.ix
_HOLD, _CV, _PY = KIND["hold"], KIND["cv"], KIND["python"]
_OUT_SIZE = OUT.size


@jit
def predictor_reset(p, s, x0):
    kind = int(p[_H.kind])
    if kind == _CV:
        basic.cv_reset(p, s, x0)
    elif kind == _PY:
        py.python_reset(p, s, x0)


@jit
def predictor_step(p, s, x, f, out):
    out[:] = 0.0
    kind = int(p[_H.kind])
    if kind == _HOLD:
        basic.hold_step(p, s, x, f, out)
    elif kind == _CV:
        basic.cv_step(p, s, x, f, out)
    elif kind == _PY:
        py.python_step(p, s, x, f, out)


@jit
def predictor_run(p, s, X, F, out):
    o = np.zeros(_OUT_SIZE)
    for k in range(X.shape[0]):
        predictor_step(p, s, X[k], F[k], o)
        out[k] = o
