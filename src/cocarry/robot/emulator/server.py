"""The emulator's network side: RTDE (30004), dashboard (29999) and script (30003/30002/30001)
servers around a :class:`~cocarry.robot.emulator.controller.UrController`, and its 500 Hz loop.

Threads: one accept thread per port, one thread per client connection (reading), one sender
thread per RTDE connection (so a slow client or an injected latency never stalls the controller),
and the real-time loop, which ticks the controller every 2 ms on an absolute schedule and hands
each started RTDE connection its output packages at the frequency it asked for.

The servers bind one address (any loopback address works: 127.0.0.2, 127.0.0.3, ...), because
ur_rtde's ports are fixed and parallel emulators need distinct hosts.
"""

from __future__ import annotations

import collections
import json
import logging
import re
import socket
import struct
import threading
import time

from .. import rtde_protocol as rp
from .controller import UrController
from .faults import parse_fault

__all__ = ["ANSWERS", "DASHBOARD_PORT", "EmulatorServer", "RTDE_PORT", "SCRIPT_PORTS"]

log = logging.getLogger("cocarry.emulator")

RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORTS = (30003, 30002, 30001)
"""Real-time (30003), secondary (30002) and primary (30001) client interfaces: all accept
URScript; ur_rtde 1.6.5 uploads its control script to 30003."""
ANSWERS = ("normal", "silent", "garbage")
_DOUBLE = struct.Struct(">d")
_UINT32X4 = struct.Struct(">IIII")


class _Outputs(dict):
    """Output values of a cycle; registers and variables nobody set read as zero."""

    def __init__(self, base: dict, ctrl: UrController):
        super().__init__(base)
        self._ctrl = ctrl

    def __missing__(self, name):
        c = self._ctrl
        for prefix, regs in (("output_int_register_", c.out_int),
                             ("output_double_register_", c.out_double),
                             ("input_int_register_", c.in_int),
                             ("input_double_register_", c.in_double)):
            if name.startswith(prefix):
                return regs[int(name[len(prefix):])]
        typ = rp.OUTPUT_TYPES[name]
        return [0.0] * int(typ[6]) if typ.startswith("VECTOR") else 0


class _Conn:
    """A client connection: its socket and a lock for writing to it."""

    def __init__(self, sock: socket.socket, kind: str, server: EmulatorServer):
        self.sock = sock
        self.kind = kind
        self.server = server
        self.wlock = threading.Lock()
        self.closed = False
        self.peer = "?"
        try:
            host, port = sock.getpeername()[:2]
            self.peer = f"{host}:{port}"
        except OSError:
            pass

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        try:
            with self.wlock:
                self.sock.sendall(data)
        except OSError:
            self.close()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


class _RtdeConn(_Conn):
    """An RTDE session: handshake, recipes, input packages, and the sender of output packages."""

    def __init__(self, sock, server):
        super().__init__(sock, "rtde", server)
        self.outputs: list[rp.Recipe] = []
        self.inputs: dict[int, rp.Recipe] = {}
        self.started = False
        self.version = 1
        self._q: collections.deque = collections.deque()
        self._cv = threading.Condition()
        threading.Thread(target=self._sender, daemon=True, name="rtde-send").start()

    # output side ------------------------------------------------------------------
    def publish(self, values: dict, k: int, delay: float) -> None:
        """Queue this cycle's output packages (those due at their recipe's frequency)."""
        if not self.started or self.closed:
            return
        pkgs = [r.pack(values) for r in self.outputs
                if r.frequency > 0 and k % max(1, round(500.0 / r.frequency)) == 0]
        if pkgs:
            with self._cv:
                if len(self._q) > 250:          # client not reading for 0.5 s: drop oldest
                    self._q.popleft()
                self._q.append((time.monotonic() + delay, b"".join(pkgs)))
                self._cv.notify()

    def _sender(self) -> None:
        while not self.closed:
            with self._cv:
                while not self._q and not self.closed:
                    self._cv.wait(0.5)
                if self.closed:
                    return
                due, data = self._q[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._cv.wait(wait)
                    continue
                self._q.popleft()
            self.send(data)

    # input side -------------------------------------------------------------------
    def reply(self, msg_type: int, body: bytes) -> None:
        srv = self.server
        if srv.controller.silent or srv.answer == "silent":
            return
        if srv.answer == "garbage":
            self.send(srv.garbage(len(body) + 3))
            return
        self.send(rp.pack_message(msg_type, body))

    def handle(self, msg_type: int, body: bytes) -> None:
        ctrl = self.server.controller
        if msg_type == rp.REQUEST_PROTOCOL_VERSION:
            v = struct.unpack(">H", body[:2])[0] if len(body) >= 2 else 0
            ok = v in (1, 2)
            if ok:
                self.version = v
            self.reply(msg_type, bytes([1 if ok else 0]))
        elif msg_type == rp.GET_URCONTROL_VERSION:
            self.reply(msg_type, _UINT32X4.pack(*ctrl.version))
        elif msg_type == rp.SETUP_OUTPUTS:
            freq = _DOUBLE.unpack(body[:8])[0] if self.version >= 2 else 125.0
            names = [n for n in body[8 if self.version >= 2 else 0:].decode(
                errors="replace").split(",") if n]
            types = [rp.OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names]
            if "NOT_FOUND" in types or not 0 < freq <= 500:
                self.reply(msg_type, b"\x00" + ",".join(types).encode())
                return
            rid = len(self.outputs) + 1
            self.outputs.append(rp.Recipe(rid, tuple(names), tuple(types), frequency=freq))
            self.reply(msg_type, bytes([rid]) + ",".join(types).encode())
        elif msg_type == rp.SETUP_INPUTS:
            names = [n for n in body.decode(errors="replace").split(",") if n]
            types = [rp.INPUT_TYPES.get(n, "NOT_FOUND") for n in names]
            if "NOT_FOUND" in types:
                self.reply(msg_type, b"\x00" + ",".join(types).encode())
                return
            rid = len(self.inputs) + 1
            self.inputs[rid] = rp.Recipe(rid, tuple(names), tuple(types))
            self.reply(msg_type, bytes([rid]) + ",".join(types).encode())
        elif msg_type == rp.START:
            self.started = bool(self.outputs) or bool(self.inputs)
            self.reply(msg_type, bytes([1 if self.started else 0]))
        elif msg_type == rp.PAUSE:
            self.started = False
            self.reply(msg_type, b"\x01")
        elif msg_type == rp.DATA_PACKAGE:
            rid = body[0] if body else -1
            recipe = self.inputs.get(rid)
            if recipe is None or len(body) != recipe.size:
                self.send(rp.text_message(f"data package for unknown input recipe {rid} or "
                                          f"of wrong size {len(body)}"))
                return
            if self.started:
                ctrl.write_inputs(recipe.unpack(body), rid)
        else:  # read_message only returns known types; the text message is controller -> client
            self.send(rp.text_message(f"unexpected message type {chr(msg_type)!r}"))

    def serve(self) -> None:
        try:
            while not self.closed:
                msg_type, body = rp.read_message(self.sock)
                self.handle(msg_type, body)
        except (OSError, rp.RtdeProtocolError, struct.error, IndexError) as exc:
            if not self.closed:
                log.info("RTDE %s: %s", self.peer, exc)
        finally:
            self.close()
            with self._cv:
                self._cv.notify_all()


# dashboard server answers (PolyScope 5): command -> reply (callables take the controller)
def _dashboard_reply(ctrl: UrController, line: str) -> str | None:
    cmd = line.strip()
    low = cmd.lower()
    from .controller import RuntimeState

    if low == "polyscopeversion":
        return f"URSoftware {'.'.join(map(str, ctrl.version))} (emulated by cocarry)"
    if low == "get serial number":
        return ctrl.serial
    if low == "is in remote control":
        return "true" if ctrl.remote_control else "false"
    if low == "stop":
        ctrl.stop_program("dashboard stop")
        return "Stopped"
    if low == "programstate":
        return f"{RuntimeState.NAMES[ctrl.runtime_state]} {ctrl.program_name}"
    if low == "running":
        return f"Program running: {str(ctrl.runtime_state == RuntimeState.PLAYING).lower()}"
    if low == "robotmode":
        return "Robotmode: RUNNING"
    if low == "safetystatus" or low == "safetymode":
        word = "Safetystatus" if low == "safetystatus" else "Safetymode"
        state = ("ROBOT_EMERGENCY_STOP" if ctrl.estop else "PROTECTIVE_STOP"
                 if ctrl.protective_stop else "NORMAL")
        return f"{word}: {state}"
    if low == "unlock protective stop":
        if ctrl.unlock_protective_stop():
            return "Protective stop releasing"
        return "Cannot unlock protective stop: the robot is not protective stopped"
    if low == "close safety popup":
        return "closing safety popup"
    if low == "close popup":
        return "closing popup"
    if low == "get robot model":
        return "UR10"
    if low == "power on":
        return "Powering on"
    if low == "brake release":
        return "Brake releasing"
    if low == "quit":
        return None
    return f"could not understand: '{cmd}'"


_PROGRAM_DEF = re.compile(r"^def\s+(\w+)\s*\(\s*\)\s*:", re.M)
_REG_OFFSET = re.compile(r"global\s+reg_offset_int\s*=\s*(\d+)")


class EmulatorServer:
    """The emulator: servers + real-time loop around ``controller``.

    Parameters
    ----------
    controller: the :class:`UrController`.
    host: address to bind (a loopback address for tests; 0.0.0.0 to be reachable from outside).
    answer: ``'normal'``; ``'silent'`` (accept connections, never answer) or ``'garbage'``
        (answer every RTDE request with random bytes) emulate a device that is not a UR.
    out: where messages go (a text stream).
    """

    def __init__(self, controller: UrController, host: str = "127.0.0.1", *,
                 answer: str = "normal", out=None):
        if answer not in ANSWERS:
            raise ValueError(f"answer: one of {ANSWERS}, got {answer!r}")
        self.controller = controller
        self.host = host
        self.answer = answer
        self.out = out
        self.conns: list[_Conn] = []
        self._lock = threading.Lock()
        self._listeners: list[socket.socket] = []
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.refuse_until = 0.0
        controller.on_event = lambda ev: self.say(f"[t={ev['t']:.3f} s] {ev['event']}")

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Bind every port (``OSError`` naming the port if one is taken) and start the threads."""
        for port in (RTDE_PORT, DASHBOARD_PORT, *SCRIPT_PORTS):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((self.host, port))
            except OSError as exc:
                s.close()
                self.close()
                raise OSError(exc.errno, f"cannot listen on {self.host}:{port}: "
                              f"{exc.strerror}") from None
            s.listen(8)
            self._listeners.append(s)
            self._spawn(self._accept_loop, s, port)
        self._spawn(self._rt_loop)

    def _spawn(self, fn, *args) -> None:
        t = threading.Thread(target=fn, args=args, daemon=True, name=fn.__name__)
        t.start()
        self._threads.append(t)

    def close(self) -> None:
        """Stop the loop, close every connection and listener."""
        self._stop.set()
        for s in self._listeners:
            try:
                s.close()
            except OSError:
                pass
        self._listeners.clear()
        self.drop_connections()
        self.controller.plant.close()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until :meth:`close` (``True``) or the timeout."""
        return self._stop.wait(timeout)

    # ------------------------------------------------------------------ connections
    def _accept_loop(self, lsock: socket.socket, port: int) -> None:
        while not self._stop.is_set():
            try:
                sock, _ = lsock.accept()
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if time.monotonic() < self.refuse_until:   # after drop=S: hang up at once
                sock.close()
                continue
            if port == RTDE_PORT:
                conn = _RtdeConn(sock, self)
                self.controller.stats.rtde_connections += 1
                target = conn.serve
            elif port == DASHBOARD_PORT:
                conn = _Conn(sock, "dashboard", self)
                target = lambda c=conn: self._serve_dashboard(c)  # noqa: E731
            else:
                conn = _Conn(sock, f"script:{port}", self)
                target = lambda c=conn: self._serve_script(c)  # noqa: E731
            with self._lock:
                self.conns = [c for c in self.conns if not c.closed] + [conn]
            threading.Thread(target=target, daemon=True, name=f"conn-{port}").start()

    def drop_connections(self) -> None:
        """Close every client connection (the listeners stay)."""
        with self._lock:
            conns, self.conns = self.conns, []
        for c in conns:
            c.close()

    def garbage(self, n: int) -> bytes:
        """``n`` random bytes that do not start a valid RTDE header."""
        b = bytearray(self.controller.rng.randbytes(max(3, int(n))))
        b[2] = 0x00  # message type 0 does not exist
        return bytes(b)

    def _serve_dashboard(self, conn: _Conn) -> None:
        ctrl = self.controller
        silent = lambda: ctrl.silent or self.answer == "silent"  # noqa: E731
        if not silent():
            conn.send(b"Connected: Universal Robots Dashboard Server\n")
        buf = b""
        try:
            while not conn.closed:
                chunk = conn.sock.recv(4096)
                if not chunk:
                    break
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    text = line.decode(errors="replace").strip()
                    with ctrl.lock:
                        d = ctrl.stats.dashboard_commands
                        d[text] = d.get(text, 0) + 1
                    reply = _dashboard_reply(ctrl, text)
                    if reply is None:
                        conn.send(b"Disconnected\n")
                        return
                    if not silent():
                        conn.send(reply.encode() + b"\n")
        except OSError:
            pass
        finally:
            conn.close()

    def _serve_script(self, conn: _Conn) -> None:
        """Collect URScript; a complete ``def NAME(): ... end`` program replaces the running one.
        The ur_rtde control script is recognised (and its register offset read); anything else
        is counted and reported as not emulated."""
        ctrl = self.controller
        buf = ""
        try:
            while not conn.closed:
                chunk = conn.sock.recv(65536)
                if not chunk:
                    break
                buf += chunk.decode(errors="replace")
                m = _PROGRAM_DEF.search(buf)
                if m is None:
                    if "\n" in buf and not buf.lstrip().startswith(("def", "sec")):
                        self._other_program(buf.strip().splitlines()[0])
                        buf = ""
                    continue
                end = re.search(r"^end\s*$", buf[m.end():], re.M)
                if end is None:
                    continue
                program = buf[m.start():m.end() + end.end()]
                buf = buf[m.end() + end.end():]
                if m.group(1) == "rtde_control" and "rtde_cmd()" in program:
                    off = _REG_OFFSET.search(program)
                    if ctrl.start_script(int(off.group(1)) if off else 0):
                        self.say(f"control script uploaded from {conn.peer} (ur_rtde "
                                 "rtde_control.script; register offset "
                                 f"{off.group(1) if off else 0})")
                    else:
                        self.say("control script refused: the robot is safety stopped")
                else:
                    self._other_program(f"def {m.group(1)}()")
        except OSError:
            pass
        finally:
            conn.close()

    def _other_program(self, what: str) -> None:
        with self.controller.lock:
            self.controller.stats.other_programs += 1
            self.controller.event(f"program not emulated: {what[:80]}")
        self.say(f"received URScript that is not the ur_rtde control script ({what[:60]!r}): "
                 "not emulated (the emulator does not interpret URScript)")

    # ------------------------------------------------------------------ real-time loop
    def _rt_loop(self) -> None:
        ctrl = self.controller
        dt = ctrl.dt
        clock = time.perf_counter
        t_next = clock()
        while not self._stop.is_set():
            try:
                values = ctrl.tick()
            except Exception as exc:  # noqa: BLE001 - report and stop: the plant failed
                self.say(f"plant failed, emulator stopping: {type(exc).__name__}: {exc}")
                log.exception("plant failed")
                self.close()
                return
            for action, value in ctrl.take_actions():
                self._network_fault(action, value)
            if not ctrl.silent:
                outputs = _Outputs(values, ctrl)
                delay = ctrl.latency + (ctrl.rng.random() * ctrl.jitter if ctrl.jitter else 0.0)
                with self._lock:
                    conns = [c for c in self.conns if isinstance(c, _RtdeConn)]
                for c in conns:
                    c.publish(outputs, ctrl.k, delay)
            t_next += dt
            wait = t_next - clock()
            if wait > 0:
                # sleep, no spinning: a spin would hold the GIL that the connection threads need
                # to apply the clients' packages before the next cycle reads the registers
                time.sleep(wait)
            elif wait < -0.05:   # more than 25 cycles behind (machine overloaded): resync
                ctrl.stats.overruns += 1
                t_next = clock()

    def _network_fault(self, action: str, value) -> None:
        if action == "drop":
            self.refuse_until = time.monotonic() + (value or 0.0)
            self.drop_connections()
        elif action == "garbage":
            with self._lock:
                conns = [c for c in self.conns if isinstance(c, _RtdeConn)]
            for c in conns:
                c.send(self.garbage(64 if value is None else int(value)))

    # ------------------------------------------------------------------ control channel
    def command(self, line: str) -> str | None:
        """A control-channel command: ``fault SPEC``, ``answer MODE``, ``reset``, ``stats``,
        ``quit``, ``help``.
        Returns the reply line (``STATS {json}`` for ``stats``)."""
        parts = line.strip().split(None, 1)
        if not parts:
            return None
        word, rest = parts[0].lower(), (parts[1] if len(parts) > 1 else "")
        if word == "fault":
            try:
                spec = parse_fault(rest)
            except ValueError as exc:
                return f"error: {exc}"
            if spec.t is None:
                self.controller.apply_fault(spec)
                return f"fault {spec} injected"
            self.controller.schedule(spec)
            return f"fault {spec} scheduled"
        if word == "reset":
            self.drop_connections()
            self.controller.reset()
            return "reset: faults and counters cleared, program stopped, plant restarted"
        if word == "answer":
            if rest.strip() not in ANSWERS:
                return f"error: answer: one of {', '.join(ANSWERS)}"
            self.answer = rest.strip()
            return f"answer: {self.answer}"
        if word == "stats":
            return "STATS " + json.dumps(self.controller.stats_dict())
        if word == "quit":
            self.close()
            return "quit"
        if word == "help":
            return ("commands: fault NAME[=VALUE][@[start+|script+|servo+]T], answer "
                    "normal|silent|garbage, reset, stats, quit")
        return f"error: unknown command {word!r} (fault, reset, stats, quit, help)"

    def write_stats(self, path) -> None:
        """Write the stats JSON (atomically, strict JSON: :mod:`cocarry.outputs`)."""
        from ...outputs import write_json

        write_json(path, self.controller.stats_dict(), indent=1)

    def say(self, text: str) -> None:
        """A message line on the output stream."""
        if self.out is not None:
            try:
                print(f"emulate-ur: {text}", file=self.out, flush=True)
            except (OSError, ValueError):
                pass
