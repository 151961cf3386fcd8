"""The real UR10e behind the :class:`~cocarry.robot.backend.RobotBackend` interface, over RTDE.

Two layers:

:class:`SafeBackend`
    wraps *any* ``RobotBackend`` (the real robot, or the simulation for ``cocarry run --dry-run``)
    and puts the pure :class:`~cocarry.robot.rtde_safety.SafetyMonitor` between the pipeline and
    the robot: every reading is checked, every pose target is clamped, every cycle is timed, and
    on any fault — or any exception, or Ctrl-C inside a ``with`` block — the robot is stopped
    *before* anything else is sent, and :class:`~cocarry.robot.rtde_safety.SafetyStopError` is
    raised.

:class:`RtdeBackend`
    a ``SafeBackend`` around :class:`RtdeConnection`, the thin I/O layer over the ``ur-rtde``
    package (``rtde_control.RTDEControlInterface`` and ``rtde_receive.RTDEReceiveInterface``). It
    cannot be built without the safety layer, so the real robot is only ever driven through it.

Frames and units (all SI):

* ``RobotState.tcp_position`` / ``tcp_quat``: ``getActualTCPPose()`` — TCP pose in the **base**
  frame; the rotation vector is converted to a quaternion ``[w, x, y, z]`` here and nowhere else.
* ``RobotState.wrench``: ``getActualTCPForce()`` — force/torque at the TCP expressed in **base**
  frame axes. UR's controller subtracts the configured payload from it and ``zeroFtSensor()``
  zeroes it, so set the payload correctly (docs/real_robot.md). The thesis recorder saved it
  rotated into the TCP frame: :func:`~cocarry.robot.rtde_frames.wrench_base_to_tcp` does that.
* ``RobotState.t``: ``getTimestamp()`` — controller time since boot [s].

Commanding: ``servoL(pose, speed, acceleration, time=dt, lookahead_time, gain)`` with the pose a
base-frame ``[x, y, z, rx, ry, rz]``. We use servoL (the robot's own IK and joint control),
as thesis ch. 5 suggests, rather than servoJ with our IK: the controller's IK runs at its own
rate with the true kinematic calibration of *this* robot, whereas ours uses nominal DH
parameters. Defaults ``lookahead_time = 0.03 s`` (the smallest allowed: the lookahead filter
delays the motion by about its length — about 30 ms measured at 0.03 per
``shared/reference/ur10e.md`` — and delay inside the human-robot loop costs stability) and
``gain = 300`` (low end of [100, 2000]: softer tracking, less amplification of the force-sensor
noise that reaches the target through the admittance controller). ``speed`` and
``acceleration`` are ignored by the controller for servoL.
"""

from __future__ import annotations

import dataclasses
import datetime
import ipaddress
import logging
import math
import re
import signal
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from .._validation import as_vector, in_range, positive
from ..errors import CocarryError
from .backend import RobotBackend, RobotState
from .rtde_calls import (
    CallRunner,
    CallTimeout,
    ConstructionTimeout,
    PreflightError,
    abandon,
    guarded_construction,
    preflight,
)
from .rtde_frames import quat_to_rotvec, rotvec_to_quat, wrench_base_to_tcp
from .rtde_safety import (
    Fault,
    MonitorLimits,
    RobotHealth,
    SafetyMonitor,
    SafetyStopError,
    describe_safety_bits,
)
from .rtde_timing import CycleStats

__all__ = [
    "RTDE_PORT",
    "RobotConnectionError",
    "RtdeBackend",
    "RtdeConnection",
    "SafeBackend",
    "ServoSettings",
    "load_rtde",
    "probe_robot",
    "validate_host",
]

log = logging.getLogger("cocarry.robot.rtde")

RTDE_PORT = 30004
"""TCP port of the RTDE interface on UR controllers."""
RUNTIME_PLAYING = 2
"""``runtime_state`` of a running program (RTDE guide)."""

_HOSTNAME = r"(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9-]{1,63})*"

INSTALL_HINT = "install the optional dependency: pip install 'ur-rtde>=1.6.5,<2'"



def _warm_up_frames() -> None:
    """Run the frame conversions of :meth:`read` and :meth:`command_pose` once, before the
    watchdog is armed. They are compiled (numba): their first call in a process loads or compiles
    machine code while holding the GIL (0.3 s from the cache, seconds without one), and in
    :meth:`start` that call came after ``setWatchdog``, so the keep-alive thread could not kick and
    the robot stopped the control script ("zeroFtSensor failed on the robot")."""
    q = rotvec_to_quat(np.array([0.0, 0.1, 0.0]))
    quat_to_rotvec(q, near=np.zeros(3))
    wrench_base_to_tcp(np.zeros(6), q)

class RobotConnectionError(CocarryError):
    """The robot could not be reached or refused control (message says what to check)."""


def validate_host(host) -> str:
    """An IPv4/IPv6 address or a host name, else :class:`~cocarry.errors.CocarryError`."""
    h = str(host).strip() if host is not None else ""
    if not h:
        raise CocarryError("robot: give the robot's IP address, e.g. --robot 192.168.1.10")
    try:
        ipaddress.ip_address(h)
        return h
    except ValueError:
        pass
    if re.fullmatch(r"[0-9.]+", h) or not re.fullmatch(_HOSTNAME, h):
        raise CocarryError(f"robot: {h!r} is not a valid IP address or host name")
    return h


def probe_robot(host: str, port: int = RTDE_PORT, timeout: float = 2.0) -> None:
    """Open and close a TCP connection to the robot's RTDE port, failing within ``timeout``
    seconds with :class:`RobotConnectionError` (ur_rtde's own connect can block much longer
    when the address does not answer)."""
    timeout = positive(timeout, "connect_timeout")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except TimeoutError:
        raise RobotConnectionError(
            f"could not reach the robot at {host}:{port}: no answer within {timeout:g} s "
            "(check the cable, the robot's IP in Settings > System > Network, and that this "
            "computer is on the same subnet)") from None
    except OSError as exc:
        raise RobotConnectionError(
            f"could not reach the robot at {host}:{port}: {exc.strerror or exc} (is the robot "
            "powered on, and is the IP right?)") from None


def load_rtde():
    """Import ``(rtde_control, rtde_receive)`` from the ``ur-rtde`` package."""
    try:
        import rtde_control
        import rtde_receive
    except ImportError:
        raise CocarryError(f"the real robot needs the ur-rtde package: {INSTALL_HINT}") from None
    return rtde_control, rtde_receive


@dataclass(frozen=True)
class ServoSettings:
    """``servoL`` parameters (see the module docstring for why these values)."""

    lookahead_time: float = 0.03
    gain: float = 300.0
    speed: float = 0.25
    """Ignored by the controller for servoL; sent for completeness."""
    acceleration: float = 1.2
    """Ignored by the controller for servoL; sent for completeness."""
    stop_deceleration: float = 2.0
    """``servoStop(a)``: tool deceleration [m/s²] when stopping (ur_rtde default 10)."""

    def __post_init__(self):
        in_range(self.lookahead_time, "lookahead_time", 0.03, 0.2)
        in_range(self.gain, "gain", 100.0, 2000.0)
        positive(self.speed, "speed")
        positive(self.acceleration, "acceleration")
        positive(self.stop_deceleration, "stop_deceleration")


def _vec(values, n: int) -> np.ndarray:
    """A reading as a float array of length ``n``; missing/dropped data becomes NaN (which the
    safety monitor rejects) instead of an exception or a wrong shape."""
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.size != n:
        return np.full(n, np.nan)
    return arr


def _as_timedelta(t) -> datetime.timedelta:
    return t if isinstance(t, datetime.timedelta) else datetime.timedelta(seconds=float(t))


class RtdeConnection:
    """Thin I/O layer over ur_rtde; implements ``RobotBackend`` **without** safety checks.

    Use :class:`RtdeBackend` (which wraps it in :class:`SafeBackend`) to drive a robot.

    Every control-interface call that can block runs through a
    :class:`~cocarry.robot.rtde_calls.CallRunner` with a deadline; the constructors are guarded
    (:func:`~cocarry.robot.rtde_calls.guarded_construction`) after a
    :func:`~cocarry.robot.rtde_calls.preflight` of the controller; ``disconnect`` is left running
    in the background. A call that misses its deadline raises :class:`RobotConnectionError`
    naming it.

    Watchdog: ``setWatchdog(watchdog_hz)`` makes the control script stop when no RTDE input
    package reaches ``input_int_register_0`` for ``1/watchdog_hz`` s. Every command updates that
    register, servoL included, so the loop kicks the watchdog (``kickWatchdog``, which writes 0
    there) only in cycles that sent nothing else: a kick right after a servoL would overwrite
    the servoL command before the script read it. Between ``setWatchdog`` and the first cycle
    (zeroing the sensor, the caller's warm-up) a keep-alive thread kicks it.

    Parameters
    ----------
    host: robot IP address or host name.
    dt: cycle period [s] (0.002 for the e-Series' 500 Hz RTDE).
    servo: :class:`ServoSettings`.
    connect_timeout: seconds for each step of reaching the robot (TCP probe, each pre-flight
        step, each interface's construction).
    watchdog_hz: minimum rate of RTDE input packages before the robot's control script stops
        (``setWatchdog``); 10 Hz stops the robot within about 100 ms if this process hangs or dies.
    zero_ft: call ``zeroFtSensor()`` in :meth:`start` (nobody may touch the tool then).
    modules: ``(rtde_control, rtde_receive)`` modules (tests pass fakes); default: ur-rtde.
    probe: check the RTDE port answers and pre-flight the controller before ur_rtde gets it.
    stop_timeout: deadline of ``servoStop`` and of ``stopScript`` [s].
    sync: end each cycle when the controller's next data package arrives (phase-locked to the
        controller, see :meth:`wait_period`); ``False``: ur_rtde's free-running ``waitPeriod``
        (test doubles without a data stream).
    """

    COMMAND_TIMEOUT = 1.0
    """Deadline of one-off commands (setWatchdog, zeroFtSensor, free drive) [s]."""

    def __init__(self, host: str, dt: float = 0.002, servo: ServoSettings | None = None,
                 connect_timeout: float = 2.0, watchdog_hz: float = 10.0, zero_ft: bool = True,
                 modules=None, probe: bool = True, stop_timeout: float = 0.5,
                 sync: bool = True):
        self.host = validate_host(host)
        self.sync = bool(sync)
        self._t_read = None
        self.dt = positive(dt, "dt")
        self.servo = servo or ServoSettings()
        self.connect_timeout = positive(connect_timeout, "connect_timeout")
        self.watchdog_hz = in_range(watchdog_hz, "watchdog_hz", 1.0, 1.0 / self.dt)
        self.zero_ft = bool(zero_ft)
        self.stop_timeout = positive(stop_timeout, "stop_timeout")
        self.servo_timeout = 0.25
        """Deadline of servoL and kickWatchdog [s]: they return in microseconds unless ur_rtde
        is reconnecting inside them (a slower but returning call is caught by the cycle-time
        rule)."""
        self._modules = modules
        self._probe = bool(probe)
        self.rc = None
        self.rr = None
        self.calls: CallRunner | None = None
        self._t_cycle = None
        self._health = RobotHealth()
        self._last_rotvec = None
        self._free_axes = None
        self.free_drive_active = False
        self._sent = False
        self.lost = False
        """The connection was lost (the control interface may be reconnecting by itself): no
        more calls go to it."""
        self._keepalive: threading.Thread | None = None
        self._keepalive_stop = threading.Event()
        self.abandoned: list = []
        """ur_rtde interfaces left disconnecting in the background (see
        :func:`~cocarry.robot.rtde_calls.exit_process`)."""
        self.n_kicks = 0
        """kickWatchdog calls (keep-alive and idle cycles)."""

    # ------------------------------------------------------------------ connect
    def _call(self, what: str, timeout: float, fn, *args):
        try:
            return self.calls.call(what, timeout, fn, *args)
        except CallTimeout as exc:
            raise RobotConnectionError(f"the robot at {self.host} did not answer: {exc}") from None

    def connect(self) -> None:
        """Pre-flight the controller, open both RTDE interfaces, arm the watchdog (no motion)."""
        control, receive = self._modules or load_rtde()
        _warm_up_frames()
        t = self.connect_timeout
        if self._probe:
            probe_robot(self.host, RTDE_PORT, t)
            try:
                preflight(self.host, t)
            except PreflightError as exc:
                raise RobotConnectionError(str(exc)) from None
        self.calls = CallRunner()
        # a Ctrl-C while the interfaces are built is only noted, and raised once both are
        # assigned: it cannot interrupt a ur_rtde constructor anyway (the constructor holds the
        # GIL), and raised between the constructor's return and the assignment it would lose the
        # interface and the control script it started; raised after, stop() stops them
        interrupted: list[int] = []
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, lambda *a: interrupted.append(1)) if main else None
        try:
            self._construct(control, receive, t)
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
        if interrupted:
            raise KeyboardInterrupt
        try:
            ok = self._call("setWatchdog", self.COMMAND_TIMEOUT, self.rc.setWatchdog,
                            self.watchdog_hz)
        except BaseException:
            self._disconnect()
            raise
        if not ok:
            self._disconnect()
            raise RobotConnectionError("the robot refused setWatchdog; not starting without it")
        self._start_keepalive()

    def _construct(self, control, receive, t: float) -> None:
        freq = 1.0 / self.dt
        guard = guarded_construction if self._probe else (lambda fn, timeout, message: fn())
        try:
            self.rr = guard(lambda: receive.RTDEReceiveInterface(self.host, freq), t,
                            f"cocarry: the robot at {self.host} did not finish the RTDE receive "
                            f"interface's start-up within {t:g} s; exiting")
        except ConstructionTimeout:
            raise RobotConnectionError(f"the robot at {self.host} did not finish the RTDE "
                                       f"handshake (receive interface) within {t:g} s") from None
        except RuntimeError as exc:
            raise RobotConnectionError(f"could not reach the robot at {self.host}: RTDE receive "
                                       f"interface failed: {exc}") from None
        # the control interface uploads the control script and waits up to 5 s for it to run
        tc = t + 5.0
        try:
            self.rc = guard(lambda: control.RTDEControlInterface(self.host, freq), tc,
                            f"cocarry: the robot at {self.host} did not finish the RTDE control "
                            f"interface's start-up within {tc:g} s; exiting")
        except ConstructionTimeout:
            self._disconnect()
            raise RobotConnectionError(f"the robot at {self.host} did not start the RTDE control "
                                       f"script within {tc:g} s") from None
        except RuntimeError as exc:
            self._disconnect()
            msg = str(exc)
            if "remote control" in msg.lower():
                raise RobotConnectionError(
                    f"the robot at {self.host} refused control: remote control is disabled. On the "
                    "teach pendant enable Settings > System > Remote Control, then switch the "
                    "pendant to 'Remote Control' mode (top-right corner)") from None
            raise RobotConnectionError(f"could not start the RTDE control script on {self.host}: "
                                       f"{msg} (is the robot powered on, brakes released, and no "
                                       "other program running?)") from None

    def _start_keepalive(self) -> None:
        period = min(0.02, 0.25 / self.watchdog_hz)
        self._keepalive_stop.clear()

        def _run():
            while not self._keepalive_stop.wait(period):
                try:
                    # a generous deadline: the caller's warm-up may hold the GIL for a while
                    self._kick(self.COMMAND_TIMEOUT)
                except Exception as exc:  # noqa: BLE001 - the loop's own calls will report it
                    log.info("keep-alive kick failed: %s", exc)
                    return

        self._keepalive = threading.Thread(target=_run, daemon=True, name="rtde-keepalive")
        self._keepalive.start()

    def _stop_keepalive(self) -> None:
        if self._keepalive is not None:
            self._keepalive_stop.set()
            self._keepalive.join(0.5)
            self._keepalive = None

    def _kick(self, timeout: float | None = None) -> None:
        self.n_kicks += 1
        if not self._call("kickWatchdog", timeout or self.servo_timeout, self.rc.kickWatchdog):
            raise RuntimeError("kickWatchdog failed (connection lost?)")

    def start(self) -> RobotState:
        """Connect, arm the watchdog, zero the force/torque sensor, return the first state."""
        if self.rc is None:
            self.connect()
        self.read()
        h = self._health
        bad = ("emergency stopped" if h.emergency_stop else "protective stopped"
               if h.protective_stop else h.safety_fault)
        if bad:
            self.stop()
            raise RobotConnectionError(f"the robot at {self.host} is not ready ({bad}): clear it "
                                       "on the teach pendant first")
        if self.zero_ft:
            self.zero_ft_sensor()
        self._t_cycle = self.rc.initPeriod()
        return self.read()

    def zero_ft_sensor(self) -> None:
        """``zeroFtSensor()``: subtract the current reading from all later ones. Call with the
        robot still and nobody touching the tool or the carried object."""
        if not self._call("zeroFtSensor", self.COMMAND_TIMEOUT, self.rc.zeroFtSensor):
            raise RobotConnectionError("zeroFtSensor failed on the robot")

    # ------------------------------------------------------------------ cycle
    def read(self) -> RobotState:
        rr, rc = self.rr, self.rc
        t = float(rr.getTimestamp())
        self._t_read = t
        pose = _vec(rr.getActualTCPPose(), 6)
        wrench = _vec(rr.getActualTCPForce(), 6)
        q = _vec(rr.getActualQ(), 6)
        qd = _vec(rr.getActualQd(), 6)
        # only the receive interface's getters (and the control interface's connection flag):
        # after a dropped connection the control interface's receive thread reconnects and
        # replaces its state object, and reading it then races with that
        connected = bool(rr.isConnected()) and bool(rc.isConnected())
        self.lost = self.lost or not connected
        self._health = RobotHealth(
            connected=connected,
            protective_stop=bool(rr.isProtectiveStopped()),
            emergency_stop=bool(rr.isEmergencyStopped()),
            program_running=int(rr.getRuntimeState()) == RUNTIME_PLAYING,
            safety_fault=describe_safety_bits(int(rr.getSafetyStatusBits())),
        )
        if np.all(np.isfinite(pose)):
            quat = rotvec_to_quat(pose[3:])
            self._last_rotvec = pose[3:].copy()
        else:
            quat = np.full(4, np.nan)
        return RobotState(t=t, q=q, qd=qd, tcp_position=pose[:3].copy(), tcp_quat=quat,
                          wrench=wrench)

    def health(self) -> RobotHealth:
        """Controller status read together with the last state."""
        return self._health

    def command_pose(self, position, quat) -> None:
        if self.free_drive_active:
            raise RuntimeError("command_pose while free drive is on")
        self._stop_keepalive()
        if self.lost or not (self.rr.isConnected() and self.rc.isConnected()):
            self.lost = True
            raise RobotConnectionError("lost connection to the robot (RTDE): servoL not sent")
        s = self.servo
        rotvec = quat_to_rotvec(quat, near=self._last_rotvec)
        pose = [*map(float, position), *map(float, rotvec)]
        try:
            ok = self.calls.call("servoL", self.servo_timeout, self.rc.servoL, pose, s.speed,
                                 s.acceleration, self.dt, s.lookahead_time, s.gain)
        except CallTimeout:
            raise RobotConnectionError(
                f"lost connection to the robot: servoL did not return within "
                f"{self.servo_timeout * 1e3:.0f} ms (ur_rtde reconnects and re-uploads its "
                "script inside the call when the connection drops)") from None
        if ok is False:
            raise RobotConnectionError(f"the robot rejected servoL: {self._why_rejected()}")
        self._sent = True

    def _why_rejected(self) -> str:
        """Why ur_rtde refused a command (it returns False without saying), from the receive
        interface's newest state."""
        rr = self.rr
        try:
            if not (rr.isConnected() and self.rc.isConnected()):
                return "lost connection to the robot (RTDE)"
            if rr.isEmergencyStopped():
                return "the robot is emergency stopped"
            if rr.isProtectiveStopped():
                return "the robot is protective stopped"
            if int(rr.getRuntimeState()) != RUNTIME_PLAYING:
                return ("the RTDE control script is no longer running on the robot (stopped from "
                        "the teach pendant?)")
        except RuntimeError:
            pass
        return "connection lost or control script stopped"

    def wait_period(self) -> None:
        """End the cycle: kick the watchdog if nothing was sent this cycle, then wait for the
        controller's next data package (``sync``; else ``waitPeriod``, a free-running 2 ms)."""
        self._stop_keepalive()
        if not self._sent:
            self._kick()
        self._sent = False
        if self.sync:
            self._wait_new_data()
        else:
            self.rc.waitPeriod(_as_timedelta(self._t_cycle))
        self._t_cycle = self.rc.initPeriod()

    def _wait_new_data(self) -> None:
        """Until the controller's timestamp differs from the one last read, at most 2.5 periods
        (then the safety monitor sees a stale reading). Locking the loop's phase to the
        controller's cycle matters: the control script reads its command register once per
        cycle, and a loop that free-runs at the same period can sit where its servoL packages
        arrive on both sides of those reads, so that one replaces another unread."""
        rr, seen = self.rr, self._t_read
        end = time.perf_counter() + 2.5 * self.dt
        while rr.getTimestamp() == seen and time.perf_counter() < end:
            time.sleep(2e-4)

    def set_free_drive(self, on: bool, free_axes=None) -> None:
        """Free drive (hand guiding) on/off: ``teachMode`` / ``endTeachMode``, or
        ``freedriveMode(free_axes)`` / ``endFreedriveMode`` when ``free_axes`` (6 ints, 1 = free)
        is given (PolyScope ≥ 5.10)."""
        rc, t = self.rc, self.COMMAND_TIMEOUT
        if on and not self.free_drive_active:
            if free_axes is None:
                ok = self._call("teachMode", t, rc.teachMode)
            else:
                ok = self._call("freedriveMode", t, rc.freedriveMode,
                                [int(a) for a in free_axes], [0.0] * 6)
            if ok is False:
                raise RuntimeError("the robot refused free drive")
            self._free_axes = free_axes
            self.free_drive_active = True
            self._sent = True
        elif not on and self.free_drive_active:
            if self._free_axes is None:
                ok = self._call("endTeachMode", t, rc.endTeachMode)
            else:
                ok = self._call("endFreedriveMode", t, rc.endFreedriveMode)
            self.free_drive_active = False
            self._sent = True
            if ok is False:
                raise RuntimeError("the robot refused to end free drive")

    # ------------------------------------------------------------------ stop
    def stop(self) -> None:
        """End free drive, ``servoStop``, ``stopScript`` (each with a deadline; once one does not
        answer, nothing more is sent and the robot's watchdog stops the script), then disconnect
        in the background. Idempotent; a Ctrl-C during it is re-raised after all the steps."""
        self._stop_keepalive()
        rc = self.rc
        interrupted = False
        if rc is not None and not self.lost and not (rc.isConnected() and self.rr.isConnected()):
            self.lost = True
        if self.lost:
            log.warning("connection lost: servoStop/stopScript not sent (ur_rtde's own thread "
                        "is reconnecting); the robot's watchdog (%g Hz) stops the control "
                        "script", self.watchdog_hz)
        elif rc is not None and self.calls is not None:
            steps = []
            if self.free_drive_active:
                steps.append(("endTeachMode" if self._free_axes is None else "endFreedriveMode",
                              rc.endTeachMode if self._free_axes is None
                              else rc.endFreedriveMode, ()))
                self.free_drive_active = False
            steps += [("servoStop", rc.servoStop, (self.servo.stop_deceleration,)),
                      ("stopScript", rc.stopScript, ())]
            for what, fn, args in steps:
                try:
                    self.calls.call(what, self.stop_timeout, fn, *args)
                except CallTimeout as exc:
                    log.warning("%s while stopping; the robot's watchdog (%g Hz) stops the "
                                "control script", exc, self.watchdog_hz)
                except KeyboardInterrupt:
                    interrupted = True
                except Exception as exc:  # noqa: BLE001 - stopping must go on whatever fails
                    log.warning("%s failed while stopping: %s", what, exc)
        self._disconnect()
        if interrupted:
            raise KeyboardInterrupt

    def _disconnect(self) -> None:
        for name in ("rc", "rr"):
            iface = getattr(self, name)
            if iface is not None:
                abandon(iface, f"disconnecting {name}")
                self.abandoned.append(iface)
                setattr(self, name, None)
        if self.calls is not None:
            self.calls.close()
            self.calls = None


class SafeBackend:
    """A ``RobotBackend`` that enforces :class:`MonitorLimits` around another backend.

    Every :meth:`read` is checked (and the wrapped backend's ``health()``, when it has one);
    every :meth:`command_pose` is clamped by :meth:`SafetyMonitor.limit_command`; every
    :meth:`wait_period` is timed. A fault, or an exception from the wrapped backend, stops the
    robot at once (``inner.stop()``) and raises :class:`SafetyStopError`; after that every call but
    :meth:`stop` raises. Use it as a context manager so that *any* exception in the caller's
    loop, Ctrl-C included, also stops the robot::

        with SafeBackend(backend) as robot:
            state = robot.start()
            while ...:
                state = robot.read()
                robot.command_pose(*controller(state))
                robot.wait_period()

    Parameters
    ----------
    inner: the wrapped backend.
    limits: :class:`MonitorLimits`.
    pacer: optional object with ``init_period()`` / ``wait_period(t)`` (a
        :class:`~cocarry.robot.rtde_timing.PeriodTimer`) to hold real time around a backend that
        does not (the simulation). The RTDE connection paces itself with ``waitPeriod``.
    clock: monotonic clock for cycle timing [s].
    checked_wrench: optional ``f(state) -> (6,)``: the wrench the sensor-range rule checks,
        when the wrapped backend's raw wrench is not what a real UR would report. The
        simulation's sensor reads the payload's weight, whereas the UR's ``getActualTCPForce``
        has the configured payload removed (and is zeroed): a dry run passes the payload
        compensation here. The pipeline always gets the unmodified state.
    """

    def __init__(self, inner: RobotBackend, limits: MonitorLimits | None = None, pacer=None,
                 clock=time.perf_counter, checked_wrench=None):
        self.inner = inner
        self.dt = float(inner.dt)
        self.monitor = SafetyMonitor(limits, self.dt)
        self.pacer = pacer
        self.clock = clock
        self.checked_wrench = checked_wrench
        self.stats = CycleStats(self.dt)
        self.stopped = False
        self.stop_reason: str | None = None
        self.last_state: RobotState | None = None
        self.last_command: tuple[np.ndarray, np.ndarray] | None = None
        self._t_end = None
        self._t_pace = None
        self._started = False
        self._last_overrun_log = -math.inf

    @property
    def limits(self) -> MonitorLimits:
        return self.monitor.limits

    # ------------------------------------------------------------------ helpers
    def _fail(self, reason: str, cause: BaseException | None = None):
        self.stop(reason)
        err = SafetyStopError(reason)
        if cause is not None:
            raise err from cause
        raise err

    def _ensure_running(self):
        if self.stopped:
            raise SafetyStopError(self.stop_reason or "stopped")
        if not self._started:
            raise RuntimeError("call start() first")

    def _check(self, state: RobotState, check_range: bool = True) -> RobotState:
        health_fn = getattr(self.inner, "health", None)
        health = health_fn() if callable(health_fn) else None
        checked = state
        if self.checked_wrench is not None:
            checked = dataclasses.replace(state, wrench=np.asarray(self.checked_wrench(state)))
        fault: Fault | None = self.monitor.check_state(checked, health, check_range)
        if fault is not None:
            self._fail(fault.reason)
        self.last_state = state
        return state

    # ------------------------------------------------------------------ protocol
    def start(self) -> RobotState:
        if self.stopped:
            raise SafetyStopError(self.stop_reason or "stopped")
        self.monitor.reset()
        try:
            state = self.inner.start()
        except CocarryError:
            self.stop("start failed")
            raise
        except KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
            raise
        except BaseException as exc:
            self._fail(f"starting the robot failed: {exc}", exc)
        self._started = True
        self._check(state, check_range=False)
        self._t_end = self.clock()
        if self.pacer is not None:
            self._t_pace = self.pacer.init_period()
        return state

    def read(self) -> RobotState:
        self._ensure_running()
        try:
            state = self.inner.read()
        except KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
            raise
        except RobotConnectionError as exc:
            self._fail(str(exc), exc)
        except BaseException as exc:
            self._fail(f"reading the robot failed: {exc!r}", exc)
        return self._check(state)

    def command_pose(self, position, quat) -> None:
        self._ensure_running()
        if self.last_state is None:
            raise RuntimeError("read() before command_pose()")
        try:
            pos = as_vector(position, "position", 3)
            q = as_vector(quat, "quat", 4)
        except CocarryError as exc:
            self._fail(f"invalid pose target: {exc}", exc)
        s = self.last_state
        pos_c, q_c, fault = self.monitor.limit_command(pos, q, s.tcp_position, s.tcp_quat)
        if fault is not None:
            self._fail(fault.reason)
        try:
            self.inner.command_pose(pos_c, q_c)
        except KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
            raise
        except RobotConnectionError as exc:
            self._fail(str(exc), exc)
        except BaseException as exc:
            self._fail(f"commanding the robot failed: {exc!r}", exc)
        self.last_command = (pos_c, q_c)

    def wait_period(self) -> None:
        """End the cycle. Work time (checked for overruns *before* waiting, so a fault stops the
        robot as early as possible) is everything since the previous cycle ended, up to the
        pure wait: ``waitPeriod`` for the RTDE connection, the pacer for a paced simulation
        (whose physics step then counts as work)."""
        self._ensure_running()
        try:
            if self.pacer is not None:
                self.inner.wait_period()
            work = self.clock() - self._t_end
            if work > self.dt and self._t_end - self._last_overrun_log > 1.0:
                log.warning("cycle overrun: work took %.2f ms > %.1f ms (%d overruns so far)",
                            work * 1e3, self.dt * 1e3, self.monitor.n_overruns + 1)
                self._last_overrun_log = self._t_end
            fault = self.monitor.check_cycle(work)
            if fault is None:
                if self.pacer is not None:
                    self.pacer.wait_period(self._t_pace)
                    self._t_pace = self.pacer.init_period()
                else:
                    self.inner.wait_period()
        except KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
            raise
        except RobotConnectionError as exc:
            self._fail(str(exc), exc)
        except BaseException as exc:
            self._fail(f"waiting for the period failed: {exc!r}", exc)
        if fault is not None:
            self._fail(fault.reason)
        now = self.clock()
        period = now - self._t_end
        self._t_end = now
        self.stats.add(period, work)
        fault = self.monitor.check_period(period)
        if fault is not None:
            self._fail(fault.reason)

    def restart_timing(self) -> None:
        """Start timing the next cycle now (after one-off work between :meth:`start` and the
        loop, e.g. building the controller, which must not count as an overrun)."""
        self._ensure_running()
        self._t_end = self.clock()
        if self.pacer is not None:
            self._t_pace = self.pacer.init_period()

    def stop(self, reason: str | None = None) -> None:
        """Stop the wrapped backend (idempotent). ``reason`` is kept in :attr:`stop_reason`."""
        if self.stopped:
            return
        self.stopped = True
        self.stop_reason = reason or "stop requested"
        if reason:
            log.warning("stopping the robot: %s", reason)
        try:
            self.inner.stop()
        except Exception as exc:  # noqa: BLE001 - report, but the stop call must not raise
            log.error("stop failed: %s", exc)
        # a Ctrl-C during the stop propagates once the inner stop has done all its steps

    def __getattr__(self, name):
        # read-only pass-through to the wrapped backend's extra attributes (e.g. the
        # simulation's ``data``/``q_desired``), so the wrapper can stand in for it in logging
        if name.startswith("_") or "inner" not in self.__dict__:
            raise AttributeError(name)
        return getattr(self.inner, name)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
        elif exc_type is not None:
            self.stop(f"exception in the control loop: {exc_type.__name__}: {exc}")
        else:
            self.stop()
        return False


class RtdeBackend(SafeBackend):
    """The real UR10e over RTDE, always behind the safety layer (see the module docstring).

    Parameters
    ----------
    host: robot IP address or host name.
    limits: :class:`MonitorLimits`.
    servo: :class:`ServoSettings`.
    dt: cycle period [s].
    connect_timeout, watchdog_hz, zero_ft, modules, probe, stop_timeout, sync: see
        :class:`RtdeConnection`.
    clock: monotonic clock for cycle timing (tests inject a virtual one).
    """

    def __init__(self, host: str, limits: MonitorLimits | None = None,
                 servo: ServoSettings | None = None, dt: float = 0.002,
                 connect_timeout: float = 2.0, watchdog_hz: float = 10.0, zero_ft: bool = True,
                 modules=None, probe: bool = True, clock=time.perf_counter,
                 stop_timeout: float = 0.5, sync: bool = True):
        conn = RtdeConnection(host, dt=dt, servo=servo, connect_timeout=connect_timeout,
                              watchdog_hz=watchdog_hz, zero_ft=zero_ft, modules=modules,
                              probe=probe, stop_timeout=stop_timeout, sync=sync)
        super().__init__(conn, limits=limits, clock=clock)
        self.connection = conn

    def set_free_drive(self, on: bool, free_axes=None, zero_ft: bool = True) -> None:
        """Free drive (hand guiding) on/off; while on, :meth:`command_pose` is refused.

        Switching it on first zeroes the F/T sensor (``zero_ft``): the sensor drifts, and should
        be zeroed just before hand guiding, with nobody touching the tool."""
        self._ensure_running()
        try:
            if on and zero_ft and not self.connection.free_drive_active:
                self.connection.zero_ft_sensor()
            self.connection.set_free_drive(on, free_axes)
        except KeyboardInterrupt:
            self.stop("interrupted (Ctrl-C)")
            raise
        except RobotConnectionError as exc:
            self._fail(str(exc), exc)
        except BaseException as exc:
            self._fail(f"switching free drive failed: {exc!r}", exc)

    @staticmethod
    def wrench_tcp(state: RobotState) -> np.ndarray:
        """The state's wrench in TCP-frame axes (what the thesis recorder saved)."""
        return wrench_base_to_tcp(state.wrench, state.tcp_quat)
