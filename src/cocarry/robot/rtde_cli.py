"""Command-line pieces shared by ``cocarry record`` and ``cocarry run`` (real-robot options).

:func:`make_rtde_backend` is the one place where the CLI builds an :class:`RtdeBackend`; the tests
replace it to run the commands against the fake RTDE interfaces.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

from .._validation import positive
from ..errors import CocarryError
from .rtde_backend import RtdeBackend, ServoSettings, validate_host
from .rtde_safety import MonitorLimits

__all__ = ["SAFETY_HELP", "add_robot_arguments", "limits_from_args", "make_rtde_backend",
           "sigterm_as_interrupt"]

SAFETY_HELP = """\
safety behaviour (real robot; the same checks run in --dry-run):
  The robot is stopped (servoStop, then stopScript; free drive ended first) and the command
  exits with status 3 naming the reason, on: Ctrl-C or SIGTERM; any exception in the loop; a
  protective or emergency stop; a lost RTDE connection; the control script stopped from the
  pendant; any other controller safety fault (violation, fault, safeguard stop); a non-finite
  reading; a wrench outside --force-limit / --torque-limit (sensor range ±100 N, ±10 N·m); a
  stale reading (controller timestamp unchanged for --stale-cycles cycles, or going backwards);
  --max-overruns cycle overruns in a row, or one cycle longer than --max-cycle-time.
  Pose targets are clamped to --max-step [m] / --max-rot-step [rad] from the measured TCP pose
  and to --max-speed [m/s] / --max-angular-speed [rad/s] change per cycle; a robot too far
  from its last command to satisfy both is a fault. A robot-side watchdog (setWatchdog,
  --watchdog-hz) stops the robot if this process hangs or dies. The F/T sensor is zeroed at
  start (zeroFtSensor): keep hands off the tool until told. An unreachable robot fails within
  --connect-timeout seconds. Wrench: getActualTCPForce, at the TCP in base-frame axes.
"""


def add_robot_arguments(parser, *, motion: bool = True) -> None:
    """Connection and safety-limit options (``motion=False`` omits the command limits)."""
    d = MonitorLimits()
    s = ServoSettings()
    g = parser.add_argument_group("robot connection")
    g.add_argument("--connect-timeout", type=float, default=2.0, metavar="S",
                   help="fail if the robot does not answer within S seconds (default 2)")
    g.add_argument("--watchdog-hz", type=float, default=10.0, metavar="HZ",
                   help="robot-side watchdog: stop if not kicked at HZ (default 10)")
    g = parser.add_argument_group("safety limits")
    g.add_argument("--force-limit", type=float, default=d.force_limit, metavar="N",
                   help=f"stop if |fx|,|fy|,|fz| exceeds N newtons (default {d.force_limit:g}, "
                   "max 100)")
    g.add_argument("--torque-limit", type=float, default=d.torque_limit, metavar="NM",
                   help=f"stop if a torque exceeds NM N·m (default {d.torque_limit:g}, max 10)")
    g.add_argument("--stale-cycles", type=int, default=d.stale_cycles, metavar="N",
                   help=f"stop after N reads with the same timestamp (default {d.stale_cycles})")
    g.add_argument("--max-overruns", type=int, default=d.max_consecutive_overruns, metavar="N",
                   help="stop after N cycle overruns in a row (default "
                   f"{d.max_consecutive_overruns})")
    g.add_argument("--max-cycle-time", type=float, default=d.max_cycle_time, metavar="S",
                   help=f"stop if one cycle takes longer than S seconds (default "
                   f"{d.max_cycle_time:g})")
    if motion:
        g.add_argument("--max-step", type=float, default=d.max_step, metavar="M",
                       help=f"max distance of a target from the measured TCP (default "
                       f"{d.max_step:g} m)")
        g.add_argument("--max-rot-step", type=float, default=d.max_rot_step, metavar="RAD",
                       help=f"max target angle from the measured TCP (default {d.max_rot_step:g})")
        g.add_argument("--max-speed", type=float, default=d.max_speed, metavar="MPS",
                       help=f"max speed of the target (default {d.max_speed:g} m/s)")
        g.add_argument("--max-angular-speed", type=float, default=d.max_angular_speed,
                       metavar="RADPS",
                       help=f"max angular speed of the target (default {d.max_angular_speed:g})")
        g = parser.add_argument_group("servoL")
        g.add_argument("--lookahead", type=float, default=s.lookahead_time, metavar="S",
                       help=f"servoL lookahead time in [0.03, 0.2] s (default "
                       f"{s.lookahead_time:g}; adds about that much delay)")
        g.add_argument("--gain", type=float, default=s.gain,
                       help=f"servoL gain in [100, 2000] (default {s.gain:g})")


def limits_from_args(args) -> MonitorLimits:
    """Build (and so validate) the :class:`MonitorLimits` from parsed options."""
    d = MonitorLimits()
    kw = dict(force_limit=args.force_limit, torque_limit=args.torque_limit,
              stale_cycles=args.stale_cycles, max_consecutive_overruns=args.max_overruns,
              max_cycle_time=args.max_cycle_time)
    for name in ("max_step", "max_rot_step", "max_speed", "max_angular_speed"):
        kw[name] = getattr(args, name, getattr(d, name))
    try:
        return MonitorLimits(**kw)
    except CocarryError as exc:
        raise CocarryError(f"--{str(exc).split(':')[0].replace('_', '-')}: "
                           f"{str(exc).split(':', 1)[1].strip()}") from None


def servo_from_args(args) -> ServoSettings:
    return ServoSettings(lookahead_time=getattr(args, "lookahead", 0.03),
                         gain=getattr(args, "gain", 300.0))


def make_rtde_backend(host: str, limits: MonitorLimits, servo: ServoSettings | None = None, *,
                      connect_timeout: float = 2.0, watchdog_hz: float = 10.0) -> RtdeBackend:
    """The real-robot backend (tests replace this function to inject the fake RTDE)."""
    return RtdeBackend(validate_host(host), limits=limits, servo=servo,
                       connect_timeout=positive(connect_timeout, "--connect-timeout"),
                       watchdog_hz=watchdog_hz)


@contextmanager
def sigterm_as_interrupt():
    """Turn SIGTERM into ``KeyboardInterrupt`` so ``kill`` stops the robot like Ctrl-C does."""
    from ..errors import Terminated

    def _handler(signum, frame):
        raise Terminated

    try:
        old = signal.signal(signal.SIGTERM, _handler)
    except ValueError:  # not in the main thread
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
