"""Every injected fault stops the robot within one cycle, and no unsafe command is ever sent."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from fake_rtde import FakeRobot, fake_backend, make_modules

from cocarry.robot.backend import RobotBackend
from cocarry.robot.rtde_backend import (
    RobotConnectionError,
    RtdeBackend,
    ServoSettings,
    probe_robot,
)
from cocarry.robot.rtde_frames import quat_angle, rotvec_to_quat
from cocarry.robot.rtde_safety import MonitorLimits, SafetyStopError

DT = 0.002
LIMITS = MonitorLimits(max_step=0.01, max_rot_step=0.05, max_speed=0.5, max_angular_speed=1.0,
                      stale_cycles=5, max_consecutive_overruns=5, max_cycle_time=0.02)
K = 40  # cycle at which faults are injected


class Boom(Exception):
    pass


def aggressive_controller(seed=0):
    """Asks for wild targets (up to 1 m and 2 rad away), so the limits are exercised all along."""
    rng = np.random.default_rng(seed)

    def step(state, k):
        p = state.tcp_position + rng.normal(size=3) * rng.choice([1e-4, 0.01, 1.0])
        q = rotvec_to_quat(rng.normal(size=3) * rng.choice([1e-3, 2.0]))
        return p, q

    return step


def run_loop(robot: FakeRobot, n_cycles=200, controller=None, raise_at=None, **kw):
    """The pipeline's loop shape: read -> command -> wait. Returns the raised exception."""
    controller = controller or aggressive_controller()
    backend = fake_backend(robot, LIMITS, **kw)
    try:
        with backend:
            state = backend.start()
            for k in range(n_cycles):
                state = backend.read()
                if raise_at is not None and robot.cycle == raise_at[0]:
                    raise raise_at[1]
                backend.command_pose(*controller(state, k))
                backend.wait_period()
    except (SafetyStopError, Boom, KeyboardInterrupt) as exc:
        return backend, exc
    return backend, None


def assert_safe_commands(robot: FakeRobot):
    """Every servoL respected the step limits (vs the measured pose it was sent at) and the rate
    limits (vs the previous servoL), with the configured servo parameters."""
    prev = None
    servo = ServoSettings()
    for _, _, args in robot.calls_named("servoL"):
        pose, speed, acc, t, lookahead, gain, measured = args
        assert (t, lookahead, gain) == (DT, servo.lookahead_time, servo.gain)
        pose = np.array(pose)
        assert np.linalg.norm(pose[:3] - measured[:3]) <= LIMITS.max_step + 1e-9
        q, qm = rotvec_to_quat(pose[3:]), rotvec_to_quat(measured[3:])
        assert quat_angle(q, qm) <= LIMITS.max_rot_step + 1e-7
        if prev is not None:
            assert np.linalg.norm(pose[:3] - prev[:3]) <= LIMITS.max_speed * DT + 1e-9
            assert quat_angle(q, rotvec_to_quat(prev[3:])) <= LIMITS.max_angular_speed * DT + 1e-7
        prev = pose


def assert_stopped_at(robot: FakeRobot, cycle: int):
    names = [c[1] for c in robot.calls]
    stops = robot.calls_named("servoStop")
    assert len(stops) == 1, "servoStop must be sent exactly once"
    assert stops[0][0] == cycle, f"stopped at cycle {stops[0][0]}, expected {cycle}"
    i_stop = names.index("servoStop")
    assert names[i_stop + 1] == "stopScript"
    assert "servoL" not in names[i_stop:], "a command was sent after the stop"


# (fault, value, expected stop cycle, words in the reason)
FAULT_CASES = [
    ("nan_wrench", None, K, "non-finite"),
    ("big_wrench", 150.0, K, "fx = 150.0 N"),
    ("big_wrench", -100.5, K, "outside the sensor limit"),
    ("big_torque", 15.0, K, "torque tz"),
    ("protective_stop", None, K, "protective stop"),
    ("emergency_stop", None, K, "emergency stop"),
    ("safety_fault", None, K, "violation"),
    ("disconnect", None, K, "lost connection"),
    ("raise", None, K, "reading the robot failed"),
    ("drop", None, K, "non-finite"),
    ("script_stopped", None, K, "control script"),
    ("servo_rejected", None, K, "rejected servoL"),
    ("backwards", None, K, "went backwards"),
    ("jump", 0.05, K, "not following"),
    ("stale", None, K + LIMITS.stale_cycles - 1, "stale data"),
    ("delay", 0.003, K + LIMITS.max_consecutive_overruns - 1, "overruns in a row"),
    ("delay", 0.03, K, "cycle took"),
]


@pytest.mark.parametrize("fault, value, stop_cycle, words", FAULT_CASES,
                         ids=[f"{c[0]}-{c[1]}" for c in FAULT_CASES])
def test_fault_stops_robot_within_one_cycle(fault, value, stop_cycle, words):
    robot = FakeRobot()
    robot.inject(fault, K, value)
    backend, exc = run_loop(robot)
    assert isinstance(exc, SafetyStopError)
    assert words in exc.reason
    if fault == "disconnect":
        # a lost connection: nothing more is sent (ur_rtde's own thread may be reconnecting);
        # the robot-side watchdog stops the script
        names = [c[1] for c in robot.calls]
        assert "servoStop" not in names and "stopScript" not in names
        assert max(c[0] for c in robot.calls_named("servoL")) < stop_cycle
    else:
        assert_stopped_at(robot, stop_cycle)
    assert_safe_commands(robot)
    assert len(robot.calls_named("servoL")) >= K - 1  # it ran normally until the fault
    with pytest.raises(SafetyStopError):  # nothing works after a stop
        backend.read()
    with pytest.raises(SafetyStopError):
        backend.command_pose([0.4, -0.2, 0.5], [0, 0, 1, 0])


@pytest.mark.parametrize("fault, value, every", [
    ("stale", None, 2),      # a repeated timestamp every other cycle (dropped packets)
    ("delay", 0.003, 3),     # an isolated 3 ms overrun every third cycle
    ("big_wrench", 99.0, None),   # just inside the sensor range, all the time
])
def test_tolerated_conditions_do_not_stop_the_robot(fault, value, every):
    """No false alarms: isolated stale reads and overruns, and in-range wrenches, run on."""
    robot = FakeRobot()
    robot.inject(fault, 10, value, every=every)
    backend, exc = run_loop(robot, n_cycles=300)
    assert exc is None, exc
    assert len(robot.calls_named("servoL")) == 300
    if fault == "delay":
        assert backend.monitor.n_overruns >= 90
    assert_safe_commands(robot)


def test_no_fault_runs_to_the_end_with_safe_commands():
    robot = FakeRobot()
    backend, exc = run_loop(robot, n_cycles=300)
    assert exc is None
    assert len(robot.calls_named("servoL")) == 300
    assert backend.monitor.n_clamped > 100  # the aggressive controller was clamped
    assert_safe_commands(robot)
    assert_stopped_at(robot, 300)  # normal exit also stops (servoStop, stopScript)


@pytest.mark.parametrize("exc", [Boom("controller bug"), KeyboardInterrupt()])
def test_exception_or_ctrl_c_in_the_loop_stops_robot(exc):
    robot = FakeRobot()
    backend, raised = run_loop(robot, raise_at=(K, exc))
    assert raised is exc
    assert_stopped_at(robot, K)
    assert_safe_commands(robot)
    expected = "Ctrl-C" if isinstance(exc, KeyboardInterrupt) else "controller bug"
    assert expected in backend.stop_reason


def test_start_arms_watchdog_and_zeroes_sensor_before_motion():
    robot = FakeRobot(wrench=(3.0, -2.0, 1.0, 0.1, 0.0, 0.0))
    backend, _ = run_loop(robot, n_cycles=5)
    names = [c[1] for c in robot.calls]
    assert robot.watchdog_hz == 10.0
    assert names.index("setWatchdog") < names.index("zeroFtSensor") < names.index("servoL")
    np.testing.assert_array_equal(backend.last_state.wrench, np.zeros(6))
    # frequency given to both interfaces is 1/dt
    assert robot.calls_named("control.__init__")[0][2][1] == pytest.approx(500.0)


def test_backend_satisfies_protocol_and_reports_frames():
    robot = FakeRobot()
    backend = fake_backend(robot)
    assert isinstance(backend, RobotBackend)
    with backend:
        s = backend.start()
    np.testing.assert_allclose(s.tcp_position, [0.4, -0.2, 0.5])
    assert quat_angle(s.tcp_quat, rotvec_to_quat([0, np.pi, 0])) < 1e-12
    assert s.t == 1000.0


def test_unreachable_robot_error():
    robot = FakeRobot(reachable=False)
    with pytest.raises(RobotConnectionError, match="could not reach the robot"):
        fake_backend(robot).start()


def test_remote_control_disabled_error():
    robot = FakeRobot(remote_control=False)
    backend = fake_backend(robot)
    with pytest.raises(RobotConnectionError, match="remote control is disabled"):
        backend.start()
    assert "receive.disconnect" in [c[1] for c in robot.calls]  # nothing left open


@pytest.mark.parametrize("fault, words", [("protective_stop", "protective stopped"),
                                          ("emergency_stop", "emergency stopped"),
                                          ("safety_fault", "violation")])
def test_start_refuses_a_robot_that_is_not_ready(fault, words):
    robot = FakeRobot()
    robot.inject(fault, 0)
    with pytest.raises(RobotConnectionError, match=words):
        fake_backend(robot).start()
    names = [c[1] for c in robot.calls]
    assert "zeroFtSensor" not in names and "servoL" not in names
    assert "control.disconnect" in names


def test_probe_fails_fast_on_a_closed_port():
    # loopback only: bind a port, close it, then nobody listens there
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    t0 = time.perf_counter()
    with pytest.raises(RobotConnectionError, match="could not reach the robot at 127.0.0.1"):
        probe_robot("127.0.0.1", port, timeout=1.0)
    assert time.perf_counter() - t0 < 1.5


def test_probe_timeout_message(monkeypatch):
    def no_answer(addr, timeout):
        raise TimeoutError

    monkeypatch.setattr(socket, "create_connection", no_answer)
    with pytest.raises(RobotConnectionError, match="no answer within 2 s"):
        probe_robot("192.0.2.1", timeout=2.0)


def test_bad_backend_arguments():
    from cocarry.errors import CocarryError

    with pytest.raises(CocarryError, match="lookahead_time"):
        ServoSettings(lookahead_time=0.01)
    with pytest.raises(CocarryError, match="gain"):
        ServoSettings(gain=3000)
    with pytest.raises(CocarryError, match="not a valid IP"):
        RtdeBackend("10.0.0.300", modules=make_modules(FakeRobot()), probe=False)
    with pytest.raises(CocarryError, match="watchdog_hz"):
        RtdeBackend("10.0.0.3", watchdog_hz=0.1, modules=make_modules(FakeRobot()), probe=False)
