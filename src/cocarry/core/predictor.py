"""The entry points of every intention predictor in the core, by kind.

:func:`entries` gives a kind's C entry points ``(step, reset)`` (:mod:`.entry`, compiled or
loaded on first use): ``reset(p, s, x0)`` starts a run at position ``x0`` (3,); ``step(p, s, x, f,
out)`` consumes the TCP position ``x`` (3,) [m] and the human force ``f`` (3,) [N] (base frame)
of one sample and writes :data:`~cocarry.core.pred_common.OUT` into ``out`` (zeroed by the
caller). :func:`predictor_run` steps over whole ``(n, 3)`` recordings (row ``k`` of ``out``: the
prediction made at sample ``k``). Inputs are finite (the callers check).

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
``direct``         :mod:`.pred_direct`                   direct
``mix``            :mod:`.pred_direct`                   mix
``python``         a ``ctypes`` callback                 sbl (a Python object called back)
=================  ====================================  ==========================================
"""

from __future__ import annotations

import importlib

import numpy as np

from .jit import jit
from .pred_common import OUT

__all__ = ["entries", "predictor_run"]

_MODULES = {"hold": ("pred_basic", "hold_entries"), "cv": ("pred_basic", "cv_entries"),
            "arx-window": ("pred_arx", "entries"), "arx-rls": ("pred_rls", "entries"),
            "minjerk": ("pred_minjerk", "entries"), "narx": ("pred_narx", "entries"),
            "human-inverse": ("pred_human", "entries"), "oracle": ("pred_oracle", "entries"),
            "direct": ("pred_direct", "direct_entries"), "mix": ("pred_direct", "mix_entries")}
_OUT_SIZE = OUT.size


def entries(kind: str):
    """``(step, reset)`` C entry points of a compiled predictor kind (not ``python``)."""
    mod, fn = _MODULES[kind]
    return getattr(importlib.import_module(f"{__package__}.{mod}"), fn)()


@jit
def predictor_run(step, p, s, X, F, out):
    """Step the predictor ``(p, s)`` through ``X``, ``F`` (n, 3); row ``k`` of ``out``
    (n, OUT.size) is the output after sample ``k``."""
    o = np.zeros(_OUT_SIZE)
    for k in range(X.shape[0]):
        for c in range(_OUT_SIZE):
            o[c] = 0.0
        step(p.ctypes, p.shape[0], s.ctypes, s.shape[0], X[k].ctypes, F[k].ctypes, o.ctypes)
        for c in range(_OUT_SIZE):
            out[k, c] = o[c]
