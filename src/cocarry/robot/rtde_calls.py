"""Deadlines around ur_rtde calls that can block, and a pre-flight check of the controller.

ur_rtde 1.6.5 has no timeout on most of what can block: the RTDE handshake in the interfaces'
constructors reads without a deadline (a server that accepts and goes silent, or speaks
garbage, hangs it forever), ``servoStop`` / ``stopScript`` wait up to 300 s for the control
script's answer, ``disconnect`` sleeps 0.5 s per interface and joins a receive thread that may
itself be stuck in a reconnect, and any command reconnects *and re-uploads the control script*
from inside the call when the connection dropped. Three tools keep ``cocarry run`` / ``record``
responsive:

:class:`CallRunner`
    runs the control interface's calls on one worker thread; the caller waits with a deadline
    (interruptible by Ctrl-C) and, when it passes, gets :class:`CallTimeout` naming the call.
    The worker is then *wedged*: later calls fail at once instead of queueing behind it. This
    works because ur_rtde's methods release the GIL.
:func:`guarded_construction`
    the interfaces' *constructors* hold the GIL (pybind11 ``py::init``), so no Python thread can
    run while one blocks. A blocking read inside is interrupted with ``SIGALRM`` at the deadline
    (the constructor then raises), and a tiny watchdog process prints one line and kills this
    process if the constructor still has not returned shortly after (ur_rtde also has a
    sleep-polling loop that no signal ends).
:func:`preflight`
    before ur_rtde is handed the address, a short RTDE session (protocol version, controller
    version, an output recipe, start, one data package) and a dashboard greeting, each with a
    deadline, in plain Python sockets; so a silent or garbage-speaking server fails in seconds
    with one line naming what did not answer.
"""

from __future__ import annotations

import logging
import os
import queue
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

from . import rtde_protocol as rp

__all__ = ["CallRunner", "CallTimeout", "abandon", "abandoned_objects", "exit_process",
           "guarded_construction", "preflight"]

log = logging.getLogger("cocarry.robot.rtde")

_ABANDONED: list = []
"""ur_rtde objects whose disconnect was left running in the background: kept referenced so
that their C++ destructor (which disconnects again, sleeping) never runs on the caller."""


class CallTimeout(TimeoutError):
    """A ur_rtde call did not return within its deadline; ``what`` names it."""

    def __init__(self, what: str, timeout: float):
        super().__init__(f"{what} did not answer within {timeout:g} s")
        self.what = what
        self.timeout = timeout


class _Job:
    __slots__ = ("args", "done", "error", "fn", "result")

    def __init__(self, fn, args):
        self.fn, self.args = fn, args
        self.done = threading.Event()
        self.result = self.error = None


class CallRunner:
    """Runs calls on one daemon worker thread, each awaited with a deadline (module docstring).

    ``wedged`` is the name of the call that missed its deadline (``None`` while all is well)."""

    def __init__(self, name: str = "rtde-calls"):
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.wedged: str | None = None
        self._thread = threading.Thread(target=self._work, daemon=True, name=name)
        self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._q.get()
            if job is None:
                return
            try:
                job.result = job.fn(*job.args)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                job.error = exc
            job.done.set()

    def call(self, what: str, timeout: float, fn, *args):
        """``fn(*args)`` on the worker; its result, or :class:`CallTimeout` after ``timeout`` s
        (or at once if an earlier call wedged the worker)."""
        if self.wedged is not None:
            raise CallTimeout(f"{what} (not sent: {self.wedged} is still blocked)", 0.0)
        job = _Job(fn, args)
        self._q.put(job)
        if not job.done.wait(timeout):
            self.wedged = what
            raise CallTimeout(what, timeout)
        if job.error is not None:
            raise job.error
        return job.result

    def close(self) -> None:
        """Let the worker end after its current call (it is a daemon: never waited for)."""
        self._q.put(None)


def abandon(obj, what: str) -> threading.Thread:
    """Call ``obj.disconnect()`` in the background and do not wait for it (ur_rtde's disconnect
    sleeps 0.5 s and may block on a stuck receive thread); ``obj`` stays referenced forever."""
    _ABANDONED.append(obj)

    def _run():
        try:
            obj.disconnect()
        except Exception as exc:  # noqa: BLE001 - nobody waits for this
            log.info("%s failed: %s", what, exc)

    t = threading.Thread(target=_run, daemon=True, name=what)
    t.start()
    return t


def abandoned_objects() -> list:
    """Every object :func:`abandon` was given in this process."""
    return list(_ABANDONED)


def exit_process(status: int, abandoned) -> int:
    """End the process now with ``status`` if real ur_rtde objects (among ``abandoned``, those a
    connection left to disconnect in the background) exist, flushing stdout/stderr first; else
    return ``status``.

    ur_rtde's threads must not outlive the interpreter's shutdown: after a dropped connection
    its receive thread reconnects by itself and, in 1.6.5, a reconnect that succeeds ends in
    ``std::terminate`` (ThreadUtility replaces the running boost::thread from inside it), which
    would turn exit status 3 into SIGABRT a few milliseconds later. ``os._exit`` skips the
    shutdown; files the command wrote are closed by then."""
    real = [o for o in abandoned if type(o).__module__ in ("rtde_control", "rtde_receive")]
    if not real:
        return status
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


_GUARD = r"""
import os, select, signal, sys
pid, timeout, msg = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
ready, _, _ = select.select([sys.stdin], [], [], timeout)
if not ready:
    os.write(2, (msg + "\n").encode())
    os.kill(pid, signal.SIGKILL)
"""


class ConstructionTimeout(TimeoutError):
    """A ur_rtde constructor was interrupted at its deadline."""


def guarded_construction(fn, timeout: float, message: str):
    """``fn()`` (a ur_rtde constructor) with a deadline, see the module docstring.

    Raises :class:`ConstructionTimeout` when the deadline interrupted it. ``message`` is the line
    the watchdog process prints before killing this process if even that does not end it (then
    ``timeout + 3`` s). Without the main thread (no signals), ``fn`` runs unguarded."""
    if threading.current_thread() is not threading.main_thread():
        return fn()
    fired = []

    def _alarm(signum, frame):
        fired.append(True)

    guard = subprocess.Popen([sys.executable, "-I", "-S", "-c", _GUARD, str(os.getpid()),
                              str(timeout + 3.0), message], stdin=subprocess.PIPE)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout, 0.2)
    try:
        return fn()
    except RuntimeError:
        if fired:
            raise ConstructionTimeout(message) from None
        raise
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
        guard.stdin.close()
        try:
            guard.wait(2.0)
        except subprocess.TimeoutExpired:
            guard.kill()


class PreflightError(ConnectionError):
    """The controller did not pass the pre-flight check; the message says what failed."""


def _send(sock, msg_type: int, body: bytes = b"") -> None:
    sock.sendall(rp.pack_message(msg_type, body))


def _expect(sock, msg_type: int, what: str, deadline: float) -> bytes:
    while True:
        t, body = rp.read_message(sock, deadline)
        if t == msg_type:
            return body
        if t != rp.TEXT_MESSAGE:
            raise rp.RtdeProtocolError(f"expected the answer to {what}, got message type "
                                       f"{chr(t)!r}")


def preflight(host: str, timeout: float, port: int = 30004,
              dashboard_port: int = 29999) -> tuple[int, ...]:
    """Check that ``host`` answers like a UR controller (see the module docstring); returns its
    controller version. :class:`PreflightError` names the step that failed."""
    step = f"connecting to RTDE ({host}:{port})"
    try:
        with socket.create_connection((host, port), timeout=timeout) as s:
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            step = "the RTDE protocol-version request"
            _send(s, rp.REQUEST_PROTOCOL_VERSION, struct.pack(">H", rp.PROTOCOL_VERSION))
            body = _expect(s, rp.REQUEST_PROTOCOL_VERSION, step, time.monotonic() + timeout)
            if not body or body[0] != 1:
                raise PreflightError(f"the robot at {host} refused RTDE protocol version 2 "
                                     "(PolyScope too old? ur_rtde needs >= 3.10 / 5.x)")
            step = "the controller-version request"
            _send(s, rp.GET_URCONTROL_VERSION)
            body = _expect(s, rp.GET_URCONTROL_VERSION, step, time.monotonic() + timeout)
            version = struct.unpack(">IIII", body[:16])
            step = "the output-recipe setup"
            _send(s, rp.SETUP_OUTPUTS, struct.pack(">d", 125.0) + b"timestamp")
            body = _expect(s, rp.SETUP_OUTPUTS, step, time.monotonic() + timeout)
            if not body or body[0] == 0 or body[1:] != b"DOUBLE":
                raise rp.RtdeProtocolError(f"output setup answered {body[:40]!r}")
            step = "the start request"
            _send(s, rp.START)
            body = _expect(s, rp.START, step, time.monotonic() + timeout)
            if not body or body[0] != 1:
                raise PreflightError(f"the robot at {host} refused to start RTDE "
                                     "synchronisation")
            step = "streaming data after start"
            _expect(s, rp.DATA_PACKAGE, step, time.monotonic() + timeout)
            _send(s, rp.PAUSE)
        step = f"connecting to the dashboard server ({host}:{dashboard_port})"
        with socket.create_connection((host, dashboard_port), timeout=timeout) as d:
            step = "the dashboard server's greeting"
            d.settimeout(timeout)
            greeting = d.recv(256)
            if not greeting.startswith(b"Connected: Universal Robots Dashboard Server"):
                raise rp.RtdeProtocolError(f"dashboard greeting {greeting[:40]!r}")
    except TimeoutError:
        raise PreflightError(f"the robot at {host} did not answer {step} within {timeout:g} s "
                             "(is it a UR controller, powered on and booted?)") from None
    except rp.RtdeProtocolError as exc:
        raise PreflightError(f"the robot at {host} answered {step} with something that is not "
                             f"the UR protocol ({exc}): is {host} a UR controller?") from None
    except OSError as exc:
        raise PreflightError(f"the robot at {host} failed during {step}: "
                             f"{exc.strerror or exc}") from None
    return version
