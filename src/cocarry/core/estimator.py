"""The one entry point of every impedance estimator in the core (a switch on ``kind``).

``estimator_reset(p, s)`` starts a run; ``estimator_step(p, s, x, f, out)`` consumes the TCP
position ``x`` (3,) [m] and the human force ``f`` (3,) [N] (base frame) of one sample and writes
:data:`~cocarry.core.est_common.OUT` into ``out``; ``estimator_run(p, s, X, F, out)`` steps over
whole ``(n, 3)`` recordings. Inputs are finite (the callers check).
"""

from __future__ import annotations

import numpy as np

from . import est_online as online
from . import est_python as py
from . import est_vd as vd
from .est_common import HEADER, KIND, OUT
from .jit import jit

__all__ = ["estimator_reset", "estimator_run", "estimator_step"]

_H = HEADER.ix
_VD, _ONLINE, _PY = KIND["variable-damping"], KIND["online"], KIND["python"]
_OUT_SIZE = OUT.size


@jit
def estimator_reset(p, s):
    kind = int(p[_H.kind])
    if kind == _VD:
        vd.vd_reset(p, s)
    elif kind == _ONLINE:
        online.online_reset(p, s)
    elif kind == _PY:
        py.python_reset(p, s)


@jit
def estimator_step(p, s, x, f, out):
    out[:] = 0.0
    kind = int(p[_H.kind])
    if kind == _VD:
        vd.vd_step(p, s, x, f, out)
    elif kind == _ONLINE:
        online.online_step(p, s, x, f, out)
    elif kind == _PY:
        py.python_step(p, s, x, f, out)
    # constant (kind 0): no estimate (out.valid stays 0)


@jit
def estimator_run(p, s, X, F, out):
    o = np.empty(_OUT_SIZE)
    for k in range(X.shape[0]):
        estimator_step(p, s, X[k], F[k], o)
        for i in range(_OUT_SIZE):
            out[k, i] = o[i]
