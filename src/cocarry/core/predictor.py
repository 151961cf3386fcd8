"""The one entry point of every intention predictor in the core (a switch on ``kind``).

``predictor_reset(p, s, x0)`` starts a run at position ``x0`` (3,); ``predictor_step(p, s, x, f,
out)`` consumes the TCP position ``x`` (3,) [m] and the human force ``f`` (3,) [N] (base frame)
of one sample and writes :data:`~cocarry.core.pred_common.OUT` into ``out``;
``predictor_run(p, s, X, F, out)`` steps over whole ``(n, 3)`` recordings (row ``k`` of ``out``:
the prediction made at sample ``k``). Inputs are finite (the callers check).

=================  ====================================  ==========================================
kind               module                                predictors (``cocarry.intention`` names)
=================  ====================================  ==========================================
``hold``, ``cv``   :mod:`.pred_basic`                    hold, cv
``arx-window``     :mod:`.pred_arx`                      arx-thesis, arx
``arx-rls``        :mod:`.pred_rls`                      arx-online
``minjerk``        :mod:`.pred_minjerk`                  minjerk, minjerk-rates
``narx``           :mod:`.pred_narx`                     narx
``human-inverse``  :mod:`.pred_human`                    human-inverse
``oracle``         :mod:`.pred_oracle`                   oracle, oracle-freehand
``python``         :mod:`.pred_python`                   sbl (a Python object called back)
=================  ====================================  ==========================================
"""

from __future__ import annotations

import numpy as np

from . import pred_arx as arx
from . import pred_basic as basic
from . import pred_human as human
from . import pred_minjerk as minjerk
from . import pred_narx as narx
from . import pred_oracle as oracle
from . import pred_python as py
from . import pred_rls as rls
from .jit import jit
from .pred_common import HEADER, KIND, OUT

__all__ = ["predictor_reset", "predictor_run", "predictor_step"]

_H = HEADER.ix
_HOLD, _CV, _ARX, _RLS = KIND["hold"], KIND["cv"], KIND["arx-window"], KIND["arx-rls"]
_MJ, _NARX, _HI, _ORACLE = KIND["minjerk"], KIND["narx"], KIND["human-inverse"], KIND["oracle"]
_PY = KIND["python"]
_OUT_SIZE = OUT.size


@jit
def predictor_reset(p, s, x0):
    kind = int(p[_H.kind])
    if kind == _CV:
        basic.cv_reset(p, s, x0)
    elif kind == _ARX:
        arx.arx_reset(p, s, x0)
    elif kind == _RLS:
        rls.rls_reset(p, s, x0)
    elif kind == _MJ:
        minjerk.minjerk_reset(p, s, x0)
    elif kind == _NARX:
        narx.narx_reset(p, s, x0)
    elif kind == _HI:
        human.human_inverse_reset(p, s, x0)
    elif kind == _ORACLE:
        oracle.oracle_reset(p, s, x0)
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
    elif kind == _ARX:
        arx.arx_step(p, s, x, f, out)
    elif kind == _RLS:
        rls.rls_step(p, s, x, f, out)
    elif kind == _MJ:
        minjerk.minjerk_step(p, s, x, f, out)
    elif kind == _NARX:
        narx.narx_step(p, s, x, f, out)
    elif kind == _HI:
        human.human_inverse_step(p, s, x, f, out)
    elif kind == _ORACLE:
        oracle.oracle_step(p, s, x, f, out)
    elif kind == _PY:
        py.python_step(p, s, x, f, out)


@jit
def predictor_run(p, s, X, F, out):
    o = np.zeros(_OUT_SIZE)
    for k in range(X.shape[0]):
        predictor_step(p, s, X[k], F[k], o)
        for c in range(_OUT_SIZE):
            out[k, c] = o[c]
