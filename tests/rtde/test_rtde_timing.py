"""PeriodTimer semantics (never early, overruns return at once), cycle statistics, SIGTERM."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from cocarry.robot.rtde_cli import sigterm_as_interrupt
from cocarry.robot.rtde_timing import CycleStats, PeriodTimer


def test_period_timer_never_returns_early():
    timer = PeriodTimer(0.002)
    for _ in range(20):
        t0 = timer.init_period()
        timer.wait_period(t0)
        assert time.perf_counter() >= t0 + 0.002


def test_period_timer_returns_at_once_after_an_overrun():
    timer = PeriodTimer(0.002)
    t0 = timer.init_period() - 0.01  # the cycle's work already took 10 ms
    t = time.perf_counter()
    timer.wait_period(t0)
    assert time.perf_counter() - t < 0.001


def test_cycle_stats():
    s = CycleStats(0.002)
    for p, w in [(0.002, 0.001)] * 98 + [(0.004, 0.003), (0.0021, 0.0025)]:
        s.add(p, w)
    out = s.summary()
    assert out["n_cycles"] == 100 and out["n_overruns"] == 2
    assert out["period_error_max_s"] == pytest.approx(0.002)
    assert out["period_error_p50_s"] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(s.periods[-1], 0.0021)


def test_sigterm_becomes_keyboard_interrupt():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with sigterm_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # interrupted by the handler
    assert signal.getsignal(signal.SIGTERM) == before  # handler restored
