"""Keeping a fixed control period without RTDE (dry runs, benchmarks) and cycle statistics.

:class:`PeriodTimer` mirrors ur_rtde's ``initPeriod()`` / ``waitPeriod(t_start)`` pair: the loop
takes a start time at the top of a cycle and, at the end, waits until ``t_start + dt``. Like
ur_rtde it sleeps while more than ``spin`` seconds remain and busy-waits the rest, because
``time.sleep`` alone overshoots by 50-100 µs or more on a loaded Linux machine. A cycle whose work
already took longer than ``dt`` returns at once (an *overrun*; the next cycle starts late — the
period is not made up, exactly like ur_rtde).
"""

from __future__ import annotations

import time
from array import array

import numpy as np

from .._validation import positive

__all__ = ["CycleStats", "PeriodTimer"]


class PeriodTimer:
    """``init_period()`` / ``wait_period(t_start)`` with the semantics of ur_rtde's pair.

    Parameters
    ----------
    dt: period [s].
    spin: the last part of each wait that is busy-waited instead of slept [s].
    clock: monotonic clock [s] (``time.perf_counter``).
    """

    def __init__(self, dt: float = 0.002, spin: float = 0.0005, clock=time.perf_counter):
        self.dt = positive(dt, "dt")
        self.spin = positive(spin, "spin", allow_zero=True)
        self.clock = clock

    def init_period(self) -> float:
        """Start of a cycle (a clock reading)."""
        return self.clock()

    def wait_period(self, t_start: float) -> None:
        """Return at ``t_start + dt`` (or at once if that has passed)."""
        deadline = t_start + self.dt
        remaining = deadline - self.clock()
        if remaining > self.spin:
            time.sleep(remaining - self.spin)
        while self.clock() < deadline:
            pass


class CycleStats:
    """Cycle periods of a loop, for the jitter report (``p99`` of ``|period - dt|``)."""

    def __init__(self, dt: float):
        self.dt = positive(dt, "dt")
        self._periods = array("d")
        self._work = array("d")

    def add(self, period: float, work: float) -> None:
        self._periods.append(period)
        self._work.append(work)

    @property
    def n_cycles(self) -> int:
        return len(self._periods)

    @property
    def periods(self) -> np.ndarray:
        """Measured cycle periods [s]."""
        return np.frombuffer(self._periods, dtype=float).copy()

    def summary(self) -> dict:
        """``n_cycles``, ``n_overruns`` (work > dt), mean period and the period-error quantiles
        ``p50/p99/max`` of ``|period - dt|`` [s]."""
        if not self._periods:
            return {"n_cycles": 0, "n_overruns": 0}
        p = np.frombuffer(self._periods, dtype=float)
        w = np.frombuffer(self._work, dtype=float)
        err = np.abs(p - self.dt)
        return {
            "n_cycles": int(p.size),
            "n_overruns": int(np.sum(w > self.dt)),
            "period_mean_s": float(p.mean()),
            "period_error_p50_s": float(np.quantile(err, 0.50)),
            "period_error_p99_s": float(np.quantile(err, 0.99)),
            "period_error_max_s": float(err.max()),
            "work_p99_s": float(np.quantile(w, 0.99)),
        }
