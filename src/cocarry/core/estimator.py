"""The entry points of every impedance estimator in the core, by kind.

:func:`entries` gives a kind's C entry points ``(step, reset)`` (:mod:`.entry`, compiled or
loaded on first use): ``reset(p, s)`` starts a run; ``step(p, s, x, f, out)`` consumes the TCP
position ``x`` (3,) [m] and the human force ``f`` (3,) [N] (base frame) of one sample and
writes :data:`~cocarry.core.est_common.OUT` into ``out`` (zeroed by the caller; ``valid`` stays 0
when there is no estimate). :func:`estimator_run` steps over whole ``(n, 3)`` recordings.
Inputs are finite (the callers check).

====================  ======================  ===============================================
kind                  module                  estimators (``cocarry.impedance`` names)
====================  ======================  ===============================================
``constant``          here                    constant (no estimate)
``variable-damping``  :mod:`.est_vd`          variable-damping
``online``            :mod:`.est_online`      online
``python``            a ``ctypes`` callback   iefd, iefd5, bayes (Python objects called back)
====================  ======================  ===============================================
"""

from __future__ import annotations

import importlib

import numpy as np

from .entry import EST_RESET, EST_STEP, centry, vec
from .est_common import OUT
from .jit import jit

__all__ = ["entries", "estimator_run"]

_MODULES = {"variable-damping": "est_vd", "online": "est_online"}
_OUT_SIZE = OUT.size
_CONSTANT = []


def _constant_entries():
    """The ``constant`` kind: no estimate, nothing to reset."""
    if not _CONSTANT:
        @centry(EST_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            vec(out, 1)[0] = 0.0          # valid = 0: keep the configured admittance

        @centry(EST_RESET)
        def c_reset(p, n_p, s, n_s):
            pass
        _CONSTANT.extend((c_step, c_reset))
    return _CONSTANT[0], _CONSTANT[1]


def entries(kind: str):
    """``(step, reset)`` C entry points of a compiled estimator kind (not ``python``)."""
    if kind == "constant":
        return _constant_entries()
    return importlib.import_module(f"{__package__}.{_MODULES[kind]}").entries()


@jit
def estimator_run(step, p, s, X, F, out):
    """Step the estimator ``(p, s)`` through ``X``, ``F`` (n, 3); row ``k`` of ``out``
    (n, OUT.size) is the output after sample ``k``."""
    o = np.empty(_OUT_SIZE)
    for k in range(X.shape[0]):
        for i in range(_OUT_SIZE):
            o[i] = 0.0
        step(p.ctypes, p.shape[0], s.ctypes, s.shape[0], X[k].ctypes, F[k].ctypes, o.ctypes)
        for i in range(_OUT_SIZE):
            out[k, i] = o[i]
