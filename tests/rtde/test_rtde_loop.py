"""The run loop (shared by ``cocarry run`` on the robot and ``--dry-run``) on the fake robot."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from fake_rtde import FakeRobot, fake_backend

from cocarry.robot.rtde_loop import run_pipeline
from cocarry.robot.rtde_safety import MonitorLimits


class PushPipeline:
    """Test pipeline: the target moves along +x at `speed` m/s; `fault_at` makes it report a
    fault (like the admittance controller's own checks)."""

    def __init__(self, speed=0.1, dt=0.002, fault_at=None):
        self.speed, self.dt, self.fault_at = speed, dt, fault_at

    def reset(self, state):
        self.p = state.tcp_position.copy()
        self.q = state.tcp_quat.copy()
        self.k = 0

    def step(self, state):
        self.k += 1
        self.p = self.p + [self.speed * self.dt, 0, 0]
        fault = "force above limits.max_force" if self.k == self.fault_at else ""
        return SimpleNamespace(p_c=self.p.copy(), q_c=self.q, fault=fault,
                               force=state.wrench[:3])


def test_loop_runs_all_cycles_and_logs_sent_commands():
    robot = FakeRobot()
    res = run_pipeline(fake_backend(robot), PushPipeline(speed=0.1), 250)
    assert res.stop_reason == "" and res.n_cycles == 250
    assert res.n_clamped == 0  # 0.1 m/s is within the 0.5 m/s default
    np.testing.assert_allclose(res.log["cmd_p"], res.log["p_c"])
    # the fake robot followed: moved about 0.1 m/s * 0.5 s minus the lag
    assert 0.035 < robot.pose[0] - 0.4 < 0.05
    header, data = res.columns()
    assert data.shape == (250, len(header)) and "cmd_x" in header and "fx" in header
    assert np.isfinite(data).all()
    assert res.stats["n_cycles"] == 250


def test_fast_pipeline_is_clamped_to_max_speed():
    robot = FakeRobot()
    lim = MonitorLimits(max_speed=0.2)
    res = run_pipeline(fake_backend(robot, lim), PushPipeline(speed=1.0), 200)
    assert res.stop_reason == ""
    step = np.linalg.norm(np.diff(res.log["cmd_p"], axis=0), axis=1)
    assert step.max() <= 0.2 * 0.002 + 1e-12
    assert res.n_clamped > 150


def test_pipeline_fault_stops_the_robot_in_that_cycle():
    robot = FakeRobot()
    res = run_pipeline(fake_backend(robot), PushPipeline(fault_at=30), 200)
    assert "pipeline fault: force above" in res.stop_reason
    assert res.n_cycles == 30
    stops = robot.calls_named("servoStop")
    assert len(stops) == 1 and stops[0][0] == 29  # the 30th step runs in cycle index 29
    assert max(c[0] for c in robot.calls_named("servoL")) == 28


def test_injected_fault_is_reported_and_log_truncated():
    robot = FakeRobot()
    robot.inject("protective_stop", 50)
    res = run_pipeline(fake_backend(robot), PushPipeline(), 200)
    assert "protective stop" in res.stop_reason
    # the stop is raised by the read of cycle 50, which logged nothing: the log holds the 50
    # cycles before it, every row filled (an empty last row made signals.csv unreadable)
    assert res.n_cycles == 50 and np.isfinite(res.log["t"]).all()
    assert np.isfinite(res.log["tcp"]).all()
