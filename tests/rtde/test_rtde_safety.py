"""The pure safety logic: every rule, and the command limits as properties."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.robot.backend import RobotState
from cocarry.robot.rtde_frames import quat_angle, rotvec_to_quat
from cocarry.robot.rtde_safety import (
    MonitorLimits,
    RobotHealth,
    SafetyMonitor,
    describe_safety_bits,
)

Q0 = rotvec_to_quat([0, np.pi, 0])


def state(t=0.0, wrench=None, pos=(0.4, 0.0, 0.5), quat=Q0):
    return RobotState(t=t, q=np.zeros(6), qd=np.zeros(6), tcp_position=np.array(pos, float),
                      tcp_quat=np.array(quat, float),
                      wrench=np.zeros(6) if wrench is None else np.array(wrench, float))


def test_good_readings_pass():
    m = SafetyMonitor()
    for k in range(10):
        assert m.check_state(state(t=k * 0.002, wrench=[99, -99, 50, 9.9, -9.9, 0]),
                             RobotHealth()) is None


@pytest.mark.parametrize("health, rule", [
    (RobotHealth(connected=False), "connection"),
    (RobotHealth(protective_stop=True), "protective_stop"),
    (RobotHealth(emergency_stop=True), "emergency_stop"),
    (RobotHealth(program_running=False), "program"),
    (RobotHealth(safety_fault="violation"), "safety_fault"),
])
def test_health_faults(health, rule):
    assert SafetyMonitor().check_state(state(), health).rule == rule


@pytest.mark.parametrize("wrench, limits, rule", [
    ([0, 0, np.nan, 0, 0, 0], MonitorLimits(), "non_finite"),
    ([0, 0, np.inf, 0, 0, 0], MonitorLimits(), "non_finite"),
    ([100.5, 0, 0, 0, 0, 0], MonitorLimits(), "wrench"),
    ([0, 0, -101, 0, 0, 0], MonitorLimits(), "wrench"),
    ([0, 0, 0, 0, 10.01, 0], MonitorLimits(), "wrench"),
    ([0, 41, 0, 0, 0, 0], MonitorLimits(force_limit=40), "wrench"),
])
def test_wrench_faults(wrench, limits, rule):
    f = SafetyMonitor(limits).check_state(state(wrench=wrench), RobotHealth())
    assert f is not None and f.rule == rule


def test_non_finite_pose_fault():
    assert SafetyMonitor().check_state(state(pos=(0, np.nan, 0))).rule == "non_finite"


def test_stale_after_exactly_n_repeats_and_backwards():
    m = SafetyMonitor(MonitorLimits(stale_cycles=3))
    assert m.check_state(state(t=1.0)) is None
    assert m.check_state(state(t=1.0)) is None  # 1 repeat
    assert m.check_state(state(t=1.0)) is None  # 2 repeats
    assert m.check_state(state(t=1.0)).rule == "stale"  # 3 repeats
    m = SafetyMonitor(MonitorLimits(stale_cycles=3))
    for t in (1.0, 1.0, 1.0, 1.002, 1.002, 1.002, 1.004):  # counter resets when time advances
        assert m.check_state(state(t=t)) is None
    assert m.check_state(state(t=1.0)).rule == "stale"  # backwards


def test_overruns():
    m = SafetyMonitor(MonitorLimits(max_consecutive_overruns=3), dt=0.002)
    assert m.check_cycle(0.0025) is None
    assert m.check_cycle(0.0025) is None
    assert m.check_cycle(0.001) is None  # resets the run
    assert m.check_cycle(0.0025) is None
    assert m.check_cycle(0.0025) is None
    assert m.check_cycle(0.0025).rule == "overrun"
    assert m.n_overruns == 5
    assert SafetyMonitor(dt=0.002).check_cycle(0.021).rule == "overrun"
    assert SafetyMonitor(dt=0.002).check_period(0.021).rule == "overrun"
    assert SafetyMonitor(dt=0.002).check_period(0.019) is None


def test_safety_bits():
    assert describe_safety_bits(1) == "" and describe_safety_bits(2) == ""
    assert describe_safety_bits((1 << 8) | (1 << 10)) == "violation, stopped due to safety"


@pytest.mark.parametrize("kw", [dict(force_limit=120), dict(torque_limit=11),
                                dict(max_step=0), dict(max_speed=-1), dict(stale_cycles=0),
                                dict(max_consecutive_overruns=1.5), dict(max_rot_step=4.0),
                                dict(max_cycle_time=float("nan"))])
def test_bad_limits_raise(kw):
    with pytest.raises(CocarryError):
        MonitorLimits(**kw)


def _random_quat(rng, scale):
    return rotvec_to_quat(rng.normal(size=3) * scale)


def test_command_limits_hold_for_random_targets():
    """Property: whatever is asked, the command is within max_step/max_rot_step of the measured
    pose and within max_speed·dt / max_angular_speed·dt of the previous command."""
    lim = MonitorLimits(max_step=0.01, max_rot_step=0.05, max_speed=0.5, max_angular_speed=1.0)
    m = SafetyMonitor(lim, dt=0.002)
    rng = np.random.default_rng(1)
    meas_p, meas_q = np.array([0.4, 0.0, 0.5]), Q0.copy()
    prev_p, prev_q = meas_p.copy(), meas_q.copy()
    for _ in range(3000):
        target_p = meas_p + rng.normal(size=3) * rng.choice([1e-4, 1e-2, 1.0])
        target_q = _random_quat(rng, rng.choice([1e-3, 0.1, 2.0]))
        p, q, fault = m.limit_command(target_p, target_q, meas_p, meas_q)
        assert fault is None
        assert np.linalg.norm(p - meas_p) <= lim.max_step + 1e-12
        assert np.linalg.norm(p - prev_p) <= lim.max_speed * 0.002 + 1e-12
        assert quat_angle(q, meas_q) <= lim.max_rot_step + 1e-9
        assert quat_angle(q, prev_q) <= lim.max_angular_speed * 0.002 + 1e-9
        prev_p, prev_q = p, q
        # the "robot" follows part of the way
        meas_p = meas_p + 0.3 * (p - meas_p)
        meas_q = q if rng.random() < 0.5 else meas_q


def test_small_target_passes_unchanged_and_large_is_clamped_toward_it():
    m = SafetyMonitor(dt=0.002)
    p0 = np.array([0.4, 0.0, 0.5])
    p, q, f = m.limit_command(p0 + [1e-4, 0, 0], Q0, p0, Q0)
    np.testing.assert_allclose(p, p0 + [1e-4, 0, 0])
    assert m.n_clamped == 0
    p, q, f = m.limit_command(p0 + [1.0, 0, 0], Q0, p0, Q0)
    # moved toward the target by at most max_speed*dt from the previous command
    assert p[0] == pytest.approx(p0[0] + 1e-4 + 0.5 * 0.002)
    assert m.n_clamped == 1


def test_robot_not_following_is_a_fault():
    m = SafetyMonitor(MonitorLimits(max_step=0.01), dt=0.002)
    p0 = np.array([0.4, 0.0, 0.5])
    m.limit_command(p0, Q0, p0, Q0)
    # the robot is measured 5 cm away from where it was commanded
    _, _, fault = m.limit_command(p0, Q0, p0 + [0.05, 0, 0], Q0)
    assert fault is not None and fault.rule == "tracking"


@pytest.mark.parametrize("pos, quat", [([np.nan, 0, 0], Q0), ([0, 0, 0], [0, 0, 0, 0])])
def test_invalid_target_is_a_fault(pos, quat):
    p0 = np.array([0.4, 0.0, 0.5])
    _, _, fault = SafetyMonitor().limit_command(pos, quat, p0, Q0)
    assert fault is not None and fault.rule == "command"


@pytest.mark.parametrize("gap", [0.0, 1e-9, 1e-6])
def test_command_limits_hold_when_the_feasible_set_is_a_sliver(gap):
    """Nearly tangent balls (the robot lagging by almost max_step + max_speed·dt): alternating
    projections converge slowly there, and the fallback must still give a feasible point."""
    lim = MonitorLimits(max_step=0.01, max_speed=0.5)
    m = SafetyMonitor(lim, dt=0.002)
    p0 = np.array([0.4, 0.0, 0.5])
    m.limit_command(p0, Q0, p0, Q0)
    reach = lim.max_step + lim.max_speed * 0.002
    meas = p0 + [reach - gap, 0, 0]
    p, _, fault = m.limit_command(p0 + [0, 1.0, 0], Q0, meas, Q0)
    assert fault is None
    assert np.linalg.norm(p - meas) <= lim.max_step + 1e-12
    assert np.linalg.norm(p - p0) <= lim.max_speed * 0.002 + 1e-12
