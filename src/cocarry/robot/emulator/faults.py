"""Faults the emulator can inject (``--fault SPEC`` on the command line, ``fault SPEC`` on stdin).

A spec is ``NAME[=VALUE][@[CLOCK+]T]``: the fault ``NAME`` with an optional value, at ``T``
seconds on ``CLOCK`` (default ``servo``):

* ``servo``: after the first servoL the emulated control script executed (so a fault lands in
  the client's control loop however long its start-up took);
* ``script``: after the control script was uploaded;
* ``start``: after the emulator started.

Without ``@...`` the fault fires at once (stdin) or at the first servoL (command line).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ...errors import CocarryError

__all__ = ["FAULTS", "FaultSpec", "parse_fault"]

FAULTS: dict[str, str] = {
    "protective_stop": "protective stop: robot stops, program paused, safety bit 2",
    "estop": "emergency stop: robot stops, program stopped, safety bits 6, 7, 10",
    "script_stop": "the control script is stopped from the pendant (runtime state STOPPED)",
    "silence": "the controller stops sending (RTDE, dashboard, script) and ignores input",
    "stale": "RTDE packages keep coming but the timestamp stops advancing",
    "drop": "every client connection is closed; new ones are hung up for VALUE s (default 0)",
    "latency": "delay every outgoing RTDE package by VALUE ms (default 20)",
    "jitter": "delay every outgoing RTDE package by a random 0..VALUE ms (default 10)",
    "garbage": "send VALUE random bytes (default 64) on every RTDE connection",
    "bias": "F/T offset step: add VALUE = fx,fy,fz [N, base frame] to the reported force",
    "clear": "end silence/stale/latency/jitter and the bias (safety stops: use 'reset')",
}
"""Fault name -> what it does."""

_SPEC = re.compile(r"^(?P<name>[a-z_]+)(=(?P<value>[^@]+))?"
                   r"(@((?P<clock>start|script|servo)\+)?(?P<t>[0-9]*\.?[0-9]+))?$")


@dataclass(frozen=True)
class FaultSpec:
    """A parsed fault: ``value`` is a float, a 3-tuple (``bias``) or ``None``; ``t`` ``None`` =
    at once (or, on the command line, at the first servoL)."""

    name: str
    value: float | tuple[float, float, float] | None = None
    clock: str = "servo"
    t: float | None = None

    def __str__(self) -> str:
        v = "" if self.value is None else "=" + (",".join(f"{x:g}" for x in self.value)
                                                  if isinstance(self.value, tuple)
                                                  else f"{self.value:g}")
        at = "" if self.t is None else f"@{self.clock}+{self.t:g}"
        return f"{self.name}{v}{at}"


def parse_fault(text: str) -> FaultSpec:
    """Parse ``NAME[=VALUE][@[CLOCK+]T]`` (see the module docstring); one-line error if bad."""
    m = _SPEC.match(text.strip())
    if not m:
        raise CocarryError(f"fault: cannot parse {text!r}; expected NAME[=VALUE][@[start+|"
                           "script+|servo+]T], e.g. protective_stop@1.5 or bias=5,0,0@servo+1")
    name = m["name"]
    if name not in FAULTS:
        raise CocarryError(f"fault: unknown fault {name!r}; one of {', '.join(FAULTS)}")
    value = None
    if m["value"] is not None:
        try:
            parts = tuple(float(x) for x in m["value"].split(","))
        except ValueError:
            raise CocarryError(f"fault {name}: value {m['value']!r} is not a number") from None
        if name == "bias":
            if len(parts) != 3:
                raise CocarryError(f"fault bias: expected fx,fy,fz in N, got {m['value']!r}")
            value = parts
        elif len(parts) != 1 or parts[0] < 0:
            raise CocarryError(f"fault {name}: expected one number >= 0, got {m['value']!r}")
        else:
            value = parts[0]
    elif name == "bias":
        raise CocarryError("fault bias: give the force step, e.g. bias=5,0,0")
    t = None if m["t"] is None else float(m["t"])
    return FaultSpec(name=name, value=value, clock=m["clock"] or "servo", t=t)
