"""The real ur_rtde 1.6.5 client classes against the UR emulator, over the real TCP protocols.

One kinematic-plant emulator (a child process: ur_rtde's constructors hold the GIL) is shared by
the module; each test resets it. These tests check the emulator *with* a client we did not
write, and our RTDE backend's behaviour that only a real client shows (the watchdog kick
overwriting servoL, the keep-alive during warm-up, the pre-flight of a bad server).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

rtde_control = pytest.importorskip("rtde_control", reason="ur-rtde not installed")
rtde_receive = pytest.importorskip("rtde_receive", reason="ur-rtde not installed")

from cocarry.robot.emulator.process import EmulatorProcess  # noqa: E402
from cocarry.robot.rtde_backend import RobotConnectionError, RtdeBackend  # noqa: E402
from cocarry.robot.rtde_safety import MonitorLimits, SafetyStopError  # noqa: E402

# the fault rules under test, not the timing ones: a shared 2-core test machine can stall
# this process for tens of milliseconds
LIMITS = MonitorLimits(max_cycle_time=0.5, max_consecutive_overruns=100)


@pytest.fixture(scope="module")
def emu():
    with EmulatorProcess(plant="kinematic") as e:
        yield e


@pytest.fixture
def fresh(emu):
    emu.reset()
    return emu


def _connect(host):
    rr = rtde_receive.RTDEReceiveInterface(host, 500.0)
    rc = rtde_control.RTDEControlInterface(host, 500.0)
    return rc, rr


def _close(*ifaces):
    for i in ifaces:
        i.disconnect()


def _next_package(rr, seen):
    end = time.monotonic() + 0.01
    while rr.getTimestamp() == seen and time.monotonic() < end:
        time.sleep(2e-4)
    return rr.getTimestamp()


def _servo_run(rc, rr, n, kick_after=False, dx=1e-4):
    """``n`` servoL, each right after a new data package (the loop locked to the controller)."""
    p0 = rr.getActualTCPPose()
    seen = rr.getTimestamp()
    for k in range(n):
        seen = _next_package(rr, seen)
        p = list(p0)
        p[0] += dx * k
        assert rc.servoL(p, 0.25, 1.2, 0.002, 0.03, 300)
        if kick_after:
            rc.kickWatchdog()
    return p0


def test_real_client_starts_streams_and_uploads_the_script(fresh):
    rc, rr = _connect(fresh.host)
    try:
        ts = set()
        t_end = time.monotonic() + 0.2
        while time.monotonic() < t_end:
            ts.add(rr.getTimestamp())
            time.sleep(0.0005)
        # 500 Hz data with the controller's 2 ms timestamps (loose: the machine is shared)
        assert len(ts) >= 40
        steps = np.diff(sorted(ts))
        assert np.allclose(steps / 0.002, np.round(steps / 0.002), atol=1e-6)
        assert rc.isProgramRunning()
        assert rr.getRuntimeState() == 2
        np.testing.assert_allclose(rr.getActualTCPPose()[:3], [0.5, -0.2, 0.5], atol=1e-9)
    finally:
        _close(rc, rr)
    st = fresh.stats()
    assert st["script_uploads"] == 1
    # the dashboard questions ur_rtde asks for a host other than 127.0.0.1 / localhost
    for cmd in ("PolyscopeVersion", "get serial number", "is in remote control"):
        assert st["dashboard_commands"].get(cmd, 0) >= 1, cmd


def test_servol_is_executed_unless_a_kick_overwrites_it(fresh):
    rc, rr = _connect(fresh.host)
    try:
        p0 = _servo_run(rc, rr, 300)
        time.sleep(0.2)
        moved = rr.getActualTCPPose()[0] - p0[0]
        st = fresh.stats()
        assert st["servol_received"] == 300
        assert st["servol_executed"] >= 180        # >= 85 % when quiet; loaded machines: less
        assert moved == pytest.approx(299e-4, abs=2e-3)  # the TCP followed the targets
        # the old loop's order: servoL then kickWatchdog in the same cycle; the kick writes 0
        # to input_int_register_0 before the script reads it
        _servo_run(rc, rr, 300, kick_after=True)
        time.sleep(0.1)
        st2 = fresh.stats()
        assert st2["servol_received"] == 600
        assert st2["servol_executed"] - st["servol_executed"] < 100
    finally:
        rc.servoStop(2.0)
        rc.stopScript()
        _close(rc, rr)


def test_zero_ft_sensor_and_a_bias_step_in_base_frame(fresh):
    rc, rr = _connect(fresh.host)
    try:
        np.testing.assert_allclose(rr.getActualTCPForce(), 0.0, atol=1e-9)
        fresh.fault("bias=5,-2,1")
        time.sleep(0.05)
        np.testing.assert_allclose(rr.getActualTCPForce()[:3], [5, -2, 1], atol=1e-9)
        assert rc.zeroFtSensor()
        time.sleep(0.05)
        np.testing.assert_allclose(rr.getActualTCPForce(), 0.0, atol=1e-9)
    finally:
        rc.stopScript()
        _close(rc, rr)


def test_watchdog_stops_the_script_when_nothing_arrives(fresh):
    rc, rr = _connect(fresh.host)
    try:
        assert rc.setWatchdog(10.0)
        time.sleep(0.05)
        assert rc.isProgramRunning()
        time.sleep(0.4)
        assert not rc.isProgramRunning()
        st = fresh.stats()
        assert st["watchdog_fired"] == 1
    finally:
        _close(rc, rr)


def _backend(host, **kw):
    return RtdeBackend(host, limits=LIMITS, watchdog_hz=10.0, **kw)


def test_backend_keeps_the_watchdog_alive_until_the_loop_and_servoes_every_cycle(fresh):
    robot = _backend(fresh.host)
    with robot:
        state = robot.start()
        time.sleep(0.5)          # a slow warm-up: 5 watchdog periods without a cycle
        assert fresh.stats()["packages_by_recipe"].get("11", 0) >= 10, \
            "the keep-alive did not kick the watchdog during the warm-up"
        robot.restart_timing()
        p = state.tcp_position.copy()
        for k in range(250):
            s = robot.read()
            robot.command_pose(p + [1e-4 * k, 0, 0], s.tcp_quat)
            robot.wait_period()
            if k == 0:   # the keep-alive has ended with the first servoL
                time.sleep(0.05)
                kicks0 = fresh.stats()["packages_by_recipe"].get("11", 0)
        time.sleep(0.05)
        st = fresh.stats()
    assert st["watchdog_fired"] == 0
    assert st["packages_by_recipe"].get("11", 0) == kicks0, "kicked in a cycle that sent servoL"
    assert st["servol_received"] == 250
    # >= 85 % on a quiet machine; 65 % seen at load average 4 on 2 cores; the old kick after
    # every servoL executed 4 %
    assert st["servol_executed"] >= 125
    names = [e["event"] for e in fresh.stats()["events"]]
    assert "servoStop" in names and "stopScript" in names


@pytest.mark.parametrize("fault, words", [("protective_stop", "protective stop"),
                                          ("estop", "emergency stop"),
                                          ("script_stop", "no longer running"),
                                          ("stale", "stale data")])
def test_backend_stops_on_robot_faults(fresh, fault, words):
    robot = _backend(fresh.host)
    with pytest.raises(SafetyStopError, match=words):
        with robot:
            state = robot.start()
            robot.restart_timing()
            for k in range(1000):
                if k == 100:
                    fresh.fault(fault)
                s = robot.read()
                robot.command_pose(state.tcp_position, s.tcp_quat)
                robot.wait_period()
    assert 100 <= robot.stats.n_cycles < 160   # stopped within a few dozen cycles


@pytest.mark.parametrize("mode, words", [("silent", "did not answer"),
                                         ("garbage", "not the UR protocol")])
def test_backend_start_fails_fast_on_a_server_that_is_not_a_ur(fresh, mode, words):
    fresh.answer(mode)
    try:
        robot = _backend(fresh.host, connect_timeout=1.0)
        t0 = time.monotonic()
        with pytest.raises(RobotConnectionError, match=words):
            robot.start()
        assert time.monotonic() - t0 < 5.0
    finally:
        fresh.answer("normal")
    assert fresh.stats()["script_uploads"] == 0
