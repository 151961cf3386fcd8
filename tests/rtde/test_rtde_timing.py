"""PeriodTimer semantics (never early, overruns return at once), cycle statistics, SIGTERM."""

from __future__ import annotations

import contextlib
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


class _VirtualClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1e-6  # every reading takes a microsecond
        return self.t


class _SlowSim:
    """A stand-in simulation backend whose physics step takes `physics` seconds."""

    dt = 0.002

    def __init__(self, clock, physics):
        from cocarry.robot.backend import RobotState

        self.clock, self.physics = clock, physics
        self.state = RobotState(t=0.0, q=np.zeros(6), qd=np.zeros(6),
                                tcp_position=np.array([0.4, 0.0, 0.5]),
                                tcp_quat=np.array([1.0, 0, 0, 0]), wrench=np.zeros(6))
        self.stopped = 0

    def start(self):
        return self.state

    def read(self):
        return self.state

    def command_pose(self, p, q):
        pass

    def wait_period(self):
        self.clock.t += self.physics
        self.state.t += self.dt

    def stop(self):
        self.stopped += 1


@pytest.mark.parametrize("physics, stops", [(0.0015, False), (0.0025, True)])
def test_paced_simulation_counts_physics_as_work(physics, stops):
    from cocarry.robot.rtde_backend import SafeBackend
    from cocarry.robot.rtde_safety import SafetyStopError

    clock = _VirtualClock()
    sim = _SlowSim(clock, physics)
    robot = SafeBackend(sim, pacer=PeriodTimer(0.002, spin=0.0, clock=clock), clock=clock)
    n_done = 0
    with pytest.raises(SafetyStopError) if stops else contextlib.nullcontext():
        with robot:
            s = robot.start()
            for _ in range(50):
                robot.read()
                robot.command_pose(s.tcp_position, s.tcp_quat)
                robot.wait_period()
                n_done += 1
    assert sim.stopped == 1
    if stops:
        assert n_done == 4 and "5 cycle overruns in a row" in robot.stop_reason
    else:
        assert n_done == 50 and robot.monitor.n_overruns == 0
        # the pacer filled each period up to 2 ms
        assert np.all(robot.stats.periods >= 0.002)
