"""A monotonic clock readable from compiled code (to time the controller inside the loop)."""

from __future__ import annotations

import time

import numba
import numpy as np
from numba import types

from .jit import jit

__all__ = ["now_ns"]

if numba.config.DISABLE_JIT:
    def now_ns() -> int:
        """Monotonic time [ns]."""
        return time.perf_counter_ns()
else:
    _clock_gettime = types.ExternalFunction("clock_gettime",
                                            types.int32(types.int32, types.voidptr))
    _CLOCK_MONOTONIC = 1

    @jit
    def now_ns():
        """Monotonic time [ns] (``clock_gettime(CLOCK_MONOTONIC)``)."""
        ts = np.zeros(2, np.int64)
        _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes)
        return ts[0] * 1000000000 + ts[1]
