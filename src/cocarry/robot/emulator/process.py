"""Run ``cocarry emulate-ur`` as a child process (tests, the fault-matrix script).

The emulator must run in another process than the ur_rtde client: the client's constructors
hold the GIL while they wait for the controller's answers, so an emulator thread in the same
process could never answer.

>>> with EmulatorProcess(plant="kinematic") as emu:          # doctest: +SKIP
...     rc = rtde_control.RTDEControlInterface(emu.host, 500.0)
...     emu.stats()["servol_received"]
"""

from __future__ import annotations

import json
import os
import queue
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = ["EmulatorProcess", "free_loopback_host"]


def free_loopback_host(rng: random.Random | None = None) -> str:
    """A random 127.x.y.z address on which the emulator's ports are free (parallel test runs
    on one machine then do not collide)."""
    rng = rng or random.Random()
    for _ in range(50):
        host = f"127.{rng.randint(1, 254)}.{rng.randint(1, 254)}.{rng.randint(2, 254)}"
        socks = []
        try:
            for port in (30004, 29999, 30003, 30002, 30001):
                s = socket.socket()
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                socks.append(s)
                s.bind((host, port))
            return host
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free loopback address found for the emulator")


class EmulatorProcess:
    """``python -m cocarry emulate-ur`` in a child process (its own process group, always
    killed on :meth:`close`), with its stdin as the control channel.

    Extra keyword arguments become options (``plant='kinematic'``, ``fault=['estop@1']``, ...).
    """

    def __init__(self, host: str | None = None, *, ready_timeout: float = 60.0, env=None,
                 **options):
        self.host = host or free_loopback_host()
        argv = [sys.executable, "-m", "cocarry", "emulate-ur", "--host", self.host]
        for key, val in options.items():
            flag = "--" + key.replace("_", "-")
            for v in (val if isinstance(val, (list, tuple)) else [val]):
                if v is True:
                    argv.append(flag)
                elif v not in (None, False):
                    argv += [flag, str(v)]
        self.argv = argv
        self._lines: queue.Queue = queue.Queue()
        self.log: list[str] = []
        e = dict(os.environ if env is None else env)
        src = str(Path(__file__).resolve().parents[3])
        e["PYTHONPATH"] = src + os.pathsep + e.get("PYTHONPATH", "")
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, env=e,
                                     start_new_session=True)
        threading.Thread(target=self._reader, daemon=True).start()
        try:
            self.wait_for("listening on", ready_timeout)
        except BaseException:
            self.close()
            raise

    def _reader(self) -> None:
        for line in self.proc.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put(None)

    def wait_for(self, text: str, timeout: float = 10.0) -> str:
        """The next output line containing ``text`` (``RuntimeError`` if the emulator exited or
        the timeout passed)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise RuntimeError(f"emulator: no line with {text!r} within {timeout} s; "
                                   f"output so far: {self.log[-5:]}") from None
            if line is None:
                raise RuntimeError(f"emulator exited ({self.proc.wait()}): {self.log[-5:]}")
            self.log.append(line)
            if text in line:
                return line

    def command(self, line: str) -> None:
        """Send a control-channel line (``fault SPEC``, ``reset``, ...)."""
        self.proc.stdin.write(line.rstrip("\n") + "\n")
        self.proc.stdin.flush()

    def fault(self, spec: str) -> None:
        """Inject a fault (now, or at the spec's time) and wait for the emulator's answer."""
        self.command(f"fault {spec}")
        self.wait_for("fault ")

    def answer(self, mode: str) -> None:
        """How the servers answer from now on: ``normal``, ``silent`` or ``garbage``."""
        self.command(f"answer {mode}")
        self.wait_for("answer:")

    def reset(self) -> None:
        """Clear faults and safety stops, stop the program, restart the plant."""
        self.command("reset")
        self.wait_for("reset:")

    def stats(self, timeout: float = 10.0) -> dict:
        """The emulator's stats (:class:`~cocarry.robot.emulator.controller.Stats` and state)."""
        self.command("stats")
        return json.loads(self.wait_for("STATS ", timeout)[len("STATS "):])

    def close(self) -> None:
        """Kill the emulator (its whole process group) and wait for it."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait(10)
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
