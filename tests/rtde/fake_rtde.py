"""A fake UR10e behind fakes of ur_rtde's ``RTDEControlInterface`` / ``RTDEReceiveInterface``.

Test-only. The fake classes have the methods the backend calls, with the real package's
signatures (``test_fake_signatures.py`` compares them with the installed modules). They talk to
one :class:`FakeRobot`, which

* runs on a *virtual clock* by default (``waitPeriod`` jumps the clock instead of sleeping, and
  injected delays advance it), so fault tests are fast and deterministic; ``realtime=True`` uses
  the real clock and real sleeps;
* moves its TCP toward the last ``servoL`` target with a first-order lag (time constant ``tau``);
* records every call as ``(cycle, name, args)`` — ``cycle`` counts ``waitPeriod`` calls — so a test
  can check when the robot was stopped and that no command after it, or violating a limit, was
  sent;
* injects faults from a given cycle on (:meth:`FakeRobot.inject`).
"""

from __future__ import annotations

import datetime
import math
import time
import types

import numpy as np

FAULTS = (
    "delay",            # every getTimestamp() call takes `value` seconds (overruns)
    "stale",            # the controller timestamp stops advancing
    "drop",             # getters return [] (no data), as after a dropped packet
    "nan_wrench",       # wrench contains NaN
    "big_wrench",       # wrench fx = `value` N (default 150 N, beyond the ±100 N sensor range)
    "big_torque",       # wrench tz = `value` N·m (default 15)
    "protective_stop",  # isProtectiveStopped() and safety status bit 2
    "emergency_stop",   # isEmergencyStopped() and safety status bit 7
    "safety_fault",     # safety status bit 8 'violation' (a safety-limit fault)
    "disconnect",       # isConnected() false, servoL returns False
    "raise",            # getters raise RuntimeError (the receive thread died)
    "script_stopped",   # getRuntimeState() STOPPED (1)
    "servo_rejected",   # servoL returns False
    "backwards",        # the timestamp jumps back by 1 s
    "jump",             # the measured TCP is 5 cm (or `value` m) off along x (robot pushed/blocked)
)


class FakeRobot:
    """State of the fake robot and its fault schedule (see the module docstring)."""

    def __init__(self, dt: float = 0.002, realtime: bool = False, tau: float = 0.03,
                 position=(0.4, -0.2, 0.5), rotvec=(0.0, math.pi, 0.0),
                 q=(0.0, -1.57, 1.57, -1.57, -1.57, 0.0), remote_control: bool = True,
                 reachable: bool = True, wrench=(0.0,) * 6):
        self.dt = dt
        self.realtime = realtime
        self.tau = tau
        self.pose = np.array([*position, *rotvec], dtype=float)
        self.q = np.array(q, dtype=float)
        self.qd = np.zeros(6)
        self.wrench = np.array(wrench, dtype=float)
        self.remote_control = remote_control
        self.reachable = reachable
        self.target = None
        self.cycle = 0
        self.timestamp = 1000.0
        self._vt = 0.0
        self.faults: dict[str, tuple[int, float | None, int | None]] = {}
        self.calls: list[tuple[int, str, tuple]] = []
        self.servo_stopped = False
        self.script_stopped = False
        self.watchdog_hz = None
        self.ft_zeroed_at = None
        self.teach = False

    # ------------------------------------------------------------------ time
    def clock(self) -> float:
        return time.perf_counter() if self.realtime else self._vt

    def advance(self, seconds: float) -> None:
        if self.realtime:
            time.sleep(seconds)
        else:
            self._vt += seconds

    # ------------------------------------------------------------------ faults
    def inject(self, fault: str, at_cycle: int, value: float | None = None,
               every: int | None = None) -> None:
        """Fault ``fault`` (one of :data:`FAULTS`) from cycle ``at_cycle`` on; with ``every``,
        only in every ``every``-th cycle from then on (intermittent)."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}")
        self.faults[fault] = (at_cycle, value, every)

    def active(self, fault: str) -> bool:
        if fault not in self.faults:
            return False
        at, _, every = self.faults[fault]
        if self.cycle < at:
            return False
        return every is None or (self.cycle - at) % every == 0

    def value(self, fault: str, default: float) -> float:
        v = self.faults[fault][1]
        return default if v is None else v

    def record(self, name: str, *args) -> None:
        self.calls.append((self.cycle, name, args))

    def calls_named(self, name: str) -> list[tuple[int, str, tuple]]:
        return [c for c in self.calls if c[1] == name]

    def measured_pose(self) -> np.ndarray:
        """The TCP pose the robot reports (``jump`` offsets it)."""
        p = self.pose.copy()
        if self.active("jump"):
            p[0] += self.value("jump", 0.05)
        return p

    # ------------------------------------------------------------------ physics
    def step(self) -> None:
        """One controller period: move toward the servo target, advance the timestamp."""
        self.cycle += 1
        if not self.active("stale"):
            self.timestamp += self.dt
        if self.target is not None and not (self.servo_stopped or self.script_stopped):
            a = min(1.0, self.dt / self.tau)
            self.pose[:3] += a * (self.target[:3] - self.pose[:3])
            self.pose[3:] = self.target[3:]  # orientation follows at once (fake)


def _iso(v):
    return [float(x) for x in v]


def make_modules(robot: FakeRobot):
    """``(rtde_control, rtde_receive)`` look-alike modules bound to ``robot``."""

    class RTDEControlInterface:
        def __init__(self, hostname: str, frequency: float = -1.0, flags: int = 1,
                     ur_cap_port: int = 50002, rt_priority: int = 0):
            robot.record("control.__init__", hostname, frequency)
            if not robot.reachable:
                raise RuntimeError(f"Error: Could not connect to: {hostname} at 30004, verify "
                                   "the IP")
            if not robot.remote_control:
                raise RuntimeError("ur_rtde: Please enable remote control on the robot!")
            self.hostname = hostname
            self.frequency = frequency
            self._connected = True

        def servoL(self, pose, speed, acceleration, time, lookahead_time, gain, /):  # noqa: A002
            robot.record("servoL", list(pose), speed, acceleration, time, lookahead_time, gain,
                         robot.measured_pose())
            if robot.active("disconnect") or robot.active("servo_rejected"):
                return False
            robot.target = np.array(pose, dtype=float)
            robot.servo_stopped = False
            return True

        def servoStop(self, a: float = 10.0):
            robot.record("servoStop", a)
            robot.servo_stopped = True
            return True

        def stopScript(self):
            robot.record("stopScript")
            robot.script_stopped = True

        def initPeriod(self):
            return datetime.timedelta(seconds=robot.clock())

        def waitPeriod(self, t_cycle_start, /):
            t0 = t_cycle_start.total_seconds()
            now = robot.clock()
            deadline = t0 + robot.dt
            if robot.realtime:
                while time.perf_counter() < deadline:
                    remaining = deadline - time.perf_counter()
                    if remaining > 0.0005:
                        time.sleep(remaining - 0.0005)
            elif now < deadline:
                robot._vt = deadline
            robot.step()

        def zeroFtSensor(self):
            robot.record("zeroFtSensor")
            robot.ft_zeroed_at = robot.cycle
            robot.wrench = np.zeros(6)
            return True

        def teachMode(self):
            robot.record("teachMode")
            robot.teach = True
            return True

        def endTeachMode(self):
            robot.record("endTeachMode")
            robot.teach = False
            return True

        def freedriveMode(self, free_axes=[1, 1, 1, 1, 1, 1],  # noqa: B006 - real signature
                          feature=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]):  # noqa: B006
            robot.record("freedriveMode", list(free_axes), list(feature))
            robot.teach = True
            return True

        def endFreedriveMode(self):
            robot.record("endFreedriveMode")
            robot.teach = False
            return True

        def setWatchdog(self, min_frequency: float = 10.0):
            robot.record("setWatchdog", min_frequency)
            robot.watchdog_hz = min_frequency
            return True

        def kickWatchdog(self):
            return not robot.active("disconnect")

        def isConnected(self):
            return self._connected and not robot.active("disconnect")

        def disconnect(self):
            robot.record("control.disconnect")
            self._connected = False

    class RTDEReceiveInterface:
        def __init__(self, hostname: str, frequency: float = -1.0, variables=[],  # noqa: B006
                     verbose: bool = False, use_upper_range_registers: bool = False,
                     rt_priority: int = 0):
            robot.record("receive.__init__", hostname, frequency)
            if not robot.reachable:
                raise RuntimeError(f"Error: Could not connect to: {hostname} at 30004, verify "
                                   "the IP")
            self._connected = True

        def _get(self, value):
            if robot.active("raise"):
                raise RuntimeError("RTDEReceiveInterface: receive thread died")
            if robot.active("drop"):
                return []
            return _iso(value)

        def getTimestamp(self):
            if robot.active("raise"):
                raise RuntimeError("RTDEReceiveInterface: receive thread died")
            if robot.active("delay"):
                robot.advance(robot.value("delay", 0.003))
            t = robot.timestamp
            if robot.active("backwards"):
                t -= 1.0
            return float(t)

        def getActualTCPPose(self):
            return self._get(robot.measured_pose())

        def getActualTCPForce(self):
            w = robot.wrench.copy()
            if robot.active("nan_wrench"):
                w[2] = np.nan
            if robot.active("big_wrench"):
                w[0] = robot.value("big_wrench", 150.0)
            if robot.active("big_torque"):
                w[5] = robot.value("big_torque", 15.0)
            return self._get(w)

        def getActualQ(self):
            return self._get(robot.q)

        def getActualQd(self):
            return self._get(robot.qd)

        def isProtectiveStopped(self):
            return robot.active("protective_stop")

        def getRuntimeState(self):
            return 1 if (robot.script_stopped or robot.active("script_stopped")) else 2

        def isEmergencyStopped(self):
            return robot.active("emergency_stop")

        def getSafetyStatusBits(self):
            bits = 1
            if robot.active("protective_stop"):
                bits = 1 << 2
            if robot.active("emergency_stop"):
                bits = (1 << 7) | (1 << 6)
            if robot.active("safety_fault"):
                bits = (1 << 8) | (1 << 10)
            return bits

        def isConnected(self):
            return self._connected and not robot.active("disconnect")

        def disconnect(self):
            robot.record("receive.disconnect")
            self._connected = False

    control = types.SimpleNamespace(RTDEControlInterface=RTDEControlInterface,
                                    __name__="fake_rtde_control")
    receive = types.SimpleNamespace(RTDEReceiveInterface=RTDEReceiveInterface,
                                    __name__="fake_rtde_receive")
    return control, receive


# methods of the real interfaces that the fake implements (compared by introspection)
CONTROL_METHODS = ("__init__", "servoL", "servoStop", "stopScript", "initPeriod", "waitPeriod",
                   "zeroFtSensor", "teachMode", "endTeachMode", "freedriveMode",
                   "endFreedriveMode", "setWatchdog", "kickWatchdog", "isConnected",
                   "disconnect")
RECEIVE_METHODS = ("__init__", "getTimestamp", "getActualTCPPose", "getActualTCPForce",
                   "getActualQ", "getActualQd", "isProtectiveStopped", "isEmergencyStopped",
                   "getRuntimeState", "getSafetyStatusBits", "isConnected", "disconnect")


def fake_backend(robot: FakeRobot, limits=None, servo=None, **kw):
    """An :class:`~cocarry.robot.rtde_backend.RtdeBackend` talking to ``robot`` (virtual clock,
    no network probe). 192.0.2.1 is a documentation address: nothing is ever sent to it."""
    from cocarry.robot.rtde_backend import RtdeBackend

    kw.pop("connect_timeout", None)
    # sync=False: the fake has no data stream to lock the loop to (its clock is virtual)
    return RtdeBackend("192.0.2.1", limits=limits, servo=servo, modules=make_modules(robot),
                       probe=False, clock=robot.clock, sync=False, **kw)
