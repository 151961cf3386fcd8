"""Safety logic of the real-robot loop, as a pure component (no I/O, no clock, no threads).

:class:`SafetyMonitor` decides, from what the loop observed, whether the robot must be stopped,
and limits every pose target before it is sent. It is used by :class:`~cocarry.robot.rtde_backend.
SafeBackend` (which does the I/O: reading, commanding and stopping) in front of the real UR10e
*and* in front of the simulation backend (``cocarry run --dry-run``), so the same rules run in
both. Being pure, every rule is unit-tested directly (tests/rtde/test_safety.py).

Rules (each returns a :class:`Fault` whose ``reason`` is a one-line message):

* **connection** lost (either RTDE interface), **emergency stop**, **protective stop**, any other
  controller **safety fault** (safety status bits: violation, fault, safeguard stop, stopped due
  to safety, ...), the ur_rtde **control script not running** (stopped from the pendant);
* a reading with **non-finite** values (wrench, TCP pose, joints, timestamp);
* a **wrench outside the sensor range** (default ±100 N per force axis, ±10 N·m per torque axis,
  the UR10e wrist sensor's range);
* a **stale** reading: the controller timestamp did not advance for ``stale_cycles`` consecutive
  reads, or went backwards;
* **overruns**: ``max_consecutive_overruns`` cycles in a row whose work took longer than the period,
  or a single cycle longer than ``max_cycle_time``;
* **tracking**: the robot is so far from the previous command that no target satisfies both
  command limits below (it is not following: collision, stop, or a fault).

Command limits (:meth:`SafetyMonitor.limit_command`): the position sent is at most ``max_step``
[m] from the *measured* TCP position and at most ``max_speed·dt`` from the previous command; the
orientation at most ``max_rot_step`` [rad] from the measured one and ``max_angular_speed·dt`` from
the previous command. Targets beyond are clamped (not rejected): the robot moves toward the target
at the allowed rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import positive
from ..errors import CocarryError
from .rtde_frames import quat_angle, quat_slerp

__all__ = [
    "SAFETY_STATUS_BITS",
    "Fault",
    "RobotHealth",
    "MonitorLimits",
    "SafetyMonitor",
    "SafetyStopError",
    "describe_safety_bits",
]

# ur_rtde getSafetyStatusBits(): "Bits 0-10: Is normal mode | Is reduced mode | Is protective
# stopped | Is recovery mode | Is safeguard stopped | Is system emergency stopped | Is robot
# emergency stopped | Is emergency stopped | Is violation | Is fault | Is stopped due to safety"
SAFETY_STATUS_BITS = (
    "normal mode", "reduced mode", "protective stopped", "recovery mode", "safeguard stopped",
    "system emergency stopped", "robot emergency stopped", "emergency stopped", "violation",
    "fault", "stopped due to safety",
)  # fmt: skip
_OK_BITS = (1 << 0) | (1 << 1)  # normal or reduced mode are fine


def describe_safety_bits(bits: int) -> str:
    """Names of the bits of ``getSafetyStatusBits()`` that mean the robot is not operational
    (empty string when only 'normal mode'/'reduced mode' are set)."""
    bad = [name for i, name in enumerate(SAFETY_STATUS_BITS) if (bits >> i) & 1 and i >= 2]
    return ", ".join(bad)


class SafetyStopError(RuntimeError):
    """The loop stopped the robot because a safety rule fired; ``reason`` says which."""

    def __init__(self, reason: str):
        super().__init__(f"robot stopped: {reason}")
        self.reason = reason


@dataclass(frozen=True)
class Fault:
    """A fired safety rule: ``rule`` is a short key (e.g. ``'wrench'``), ``reason`` a message."""

    rule: str
    reason: str


@dataclass
class RobotHealth:
    """Controller-side status read with every state (the simulation reports all-good)."""

    connected: bool = True
    protective_stop: bool = False
    emergency_stop: bool = False
    program_running: bool = True
    safety_fault: str = ""
    """Description of non-operational safety status bits ('' when fine)."""


@dataclass(frozen=True)
class MonitorLimits:
    """Limits of the real-robot loop (SI units). Defaults are for a first bring-up.

    force_limit, torque_limit: per-axis range of the wrist F/T sensor [N], [N·m] — beyond it the
        reading is not trustworthy (UR10e: about ±100 N, ±10 N·m).
    max_step: max distance of a commanded TCP position from the measured one [m].
    max_rot_step: max angle of a commanded orientation from the measured one [rad].
    max_speed, max_angular_speed: max change of the command per second [m/s], [rad/s].
    stale_cycles: consecutive reads with an unchanged controller timestamp that stop the robot.
    max_consecutive_overruns: consecutive cycles longer than ``dt`` that stop the robot.
    max_cycle_time: a single cycle longer than this stops the robot [s].
    """

    force_limit: float = 100.0
    torque_limit: float = 10.0
    max_step: float = 0.02
    max_rot_step: float = 0.1
    max_speed: float = 0.5
    max_angular_speed: float = 1.0
    stale_cycles: int = 5
    max_consecutive_overruns: int = 5
    max_cycle_time: float = 0.02

    def __post_init__(self):
        for name in ("force_limit", "torque_limit", "max_step", "max_rot_step", "max_speed",
                     "max_angular_speed", "max_cycle_time"):
            positive(getattr(self, name), name)
        if self.force_limit > 100.0 or self.torque_limit > 10.0:
            raise CocarryError("force_limit/torque_limit: cannot exceed the UR10e sensor range "
                               f"(100 N, 10 N·m), got {self.force_limit}, {self.torque_limit}")
        if self.max_rot_step >= math.pi:
            raise CocarryError(f"max_rot_step: must be < pi, got {self.max_rot_step}")
        for name in ("stale_cycles", "max_consecutive_overruns"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise CocarryError(f"{name}: must be an integer >= 1, got {v!r}")


def _project(center, point, radius, dist: Callable, interp: Callable):
    """The point of the geodesic ball ``(center, radius)`` closest to ``point``."""
    d = dist(center, point)
    if d <= radius:
        return point
    return interp(center, point, radius / d)


def _lin_dist(a, b) -> float:
    return float(np.linalg.norm(np.asarray(b) - np.asarray(a)))


def _lin_interp(a, b, s):
    return a + s * (b - a)


def _two_ball_clamp(target, prev, r_prev, meas, r_meas, dist, interp, tol):
    """A point inside ball(prev, r_prev) ∩ ball(meas, r_meas), as close to ``target`` as a few
    alternating projections get (for safety any point of the intersection is acceptable), or
    ``None`` when the two balls do not intersect."""
    d_pm = dist(prev, meas)
    if d_pm > r_prev + r_meas + tol:
        return None
    p = target
    for _ in range(8):
        p = _project(prev, p, r_prev, dist, interp)
        p = _project(meas, p, r_meas, dist, interp)
        if dist(prev, p) <= r_prev + tol:
            return p
    # fall back on the point of the geodesic prev -> meas at distance max(0, d - r_meas) from
    # prev: within r_prev of prev and within r_meas of meas because d <= r_prev + r_meas.
    s = 0.0 if d_pm <= r_meas else (d_pm - r_meas) / d_pm
    return interp(prev, meas, s)


class SafetyMonitor:
    """Pure safety logic: feed it every reading and cycle time; it returns a :class:`Fault` or
    ``None``, and clamps every command. See the module docstring for the rules.

    Parameters
    ----------
    limits: the :class:`MonitorLimits`.
    dt: cycle period [s].
    """

    def __init__(self, limits: MonitorLimits | None = None, dt: float = 0.002):
        self.limits = limits or MonitorLimits()
        self.dt = positive(dt, "dt")
        self.reset()

    def reset(self) -> None:
        """Forget history (previous timestamp, command, overrun counts)."""
        self._last_t: float | None = None
        self._stale = 0
        self._overruns_in_row = 0
        self.n_overruns = 0
        """Total cycles whose work took longer than ``dt``."""
        self.n_clamped = 0
        """Total commands that had to be clamped."""
        self._prev_pos: np.ndarray | None = None
        self._prev_quat: np.ndarray | None = None

    # ------------------------------------------------------------------ readings
    def check_state(self, state, health: RobotHealth | None = None,
                    check_range: bool = True) -> Fault | None:
        """Check one reading (:class:`~cocarry.robot.backend.RobotState`) and controller health.

        ``check_range=False`` skips the sensor-range rule (used for the state returned by
        ``start()``, read right after zeroing the sensor: nothing moves before the next read)."""
        lim = self.limits
        if health is not None:
            if not health.connected:
                return Fault("connection", "lost connection to the robot (RTDE)")
            if health.emergency_stop:
                return Fault("emergency_stop", "the robot is emergency stopped")
            if health.protective_stop:
                return Fault("protective_stop", "the robot is protective stopped")
            if health.safety_fault:
                return Fault("safety_fault", f"controller safety fault: {health.safety_fault}")
            if not health.program_running:
                return Fault("program", "the RTDE control script is no longer running on the "
                             "robot (stopped from the teach pendant?)")
        for name in ("wrench", "tcp_position", "tcp_quat", "q", "qd"):
            if not np.all(np.isfinite(getattr(state, name))):
                return Fault("non_finite", f"non-finite values in the {name} reading")
        t = float(state.t)
        if not math.isfinite(t):
            return Fault("non_finite", "non-finite controller timestamp")
        w = state.wrench if check_range else np.zeros(6)
        for i, axis in enumerate(("fx", "fy", "fz")):
            if abs(w[i]) > lim.force_limit:
                return Fault("wrench", f"force {axis} = {w[i]:.1f} N is outside the sensor "
                             f"limit ±{lim.force_limit:g} N")
        for i, axis in enumerate(("tx", "ty", "tz")):
            if abs(w[3 + i]) > lim.torque_limit:
                return Fault("wrench", f"torque {axis} = {w[3 + i]:.2f} N·m is outside the "
                             f"sensor limit ±{lim.torque_limit:g} N·m")
        if self._last_t is not None:
            if t < self._last_t:
                return Fault("stale", f"controller timestamp went backwards ({self._last_t:.4f}"
                             f" s -> {t:.4f} s)")
            if t == self._last_t:
                self._stale += 1
                if self._stale >= lim.stale_cycles:
                    return Fault("stale", f"stale data: controller timestamp {t:.4f} s unchanged "
                                 f"for {self._stale} cycles")
            else:
                self._stale = 0
        self._last_t = t
        return None

    # ------------------------------------------------------------------ timing
    def check_cycle(self, work_time: float) -> Fault | None:
        """Check the work of one cycle, *before* waiting for the period: ``work_time`` is the time
        since the end of the previous period (longer than ``dt`` = an overrun)."""
        lim = self.limits
        if work_time > lim.max_cycle_time:
            return Fault("overrun", f"cycle took {work_time * 1e3:.1f} ms (limit "
                         f"{lim.max_cycle_time * 1e3:.1f} ms)")
        if work_time > self.dt:
            self.n_overruns += 1
            self._overruns_in_row += 1
            if self._overruns_in_row >= lim.max_consecutive_overruns:
                return Fault("overrun", f"{self._overruns_in_row} cycle overruns in a row (last "
                             f"{work_time * 1e3:.2f} ms > {self.dt * 1e3:.1f} ms)")
        else:
            self._overruns_in_row = 0
        return None

    def check_period(self, period: float) -> Fault | None:
        """Check a full cycle period, after waiting (catches a wait that itself hung)."""
        if period > self.limits.max_cycle_time:
            return Fault("overrun", f"cycle took {period * 1e3:.1f} ms (limit "
                         f"{self.limits.max_cycle_time * 1e3:.1f} ms)")
        return None

    # ------------------------------------------------------------------ commands
    def limit_command(self, position, quat, measured_position, measured_quat):
        """Clamp a pose target; returns ``(position, quat, fault)``.

        ``fault`` is not ``None`` when no safe target exists (the robot is further from the previous
        command than both limits together allow): then the robot must be stopped and nothing sent.
        """
        lim = self.limits
        pos = np.asarray(position, dtype=float)
        q = np.asarray(quat, dtype=float)
        mpos = np.asarray(measured_position, dtype=float)
        mq = np.asarray(measured_quat, dtype=float)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
            return None, None, Fault("command", "non-finite pose target")
        nq = float(np.linalg.norm(q))
        if not 0.5 < nq < 2.0:
            return None, None, Fault("command", f"pose target quaternion has norm {nq:.3g}")
        if abs(nq - 1.0) > 1e-12:  # leave unit targets bit-for-bit unchanged
            q = q / nq
        prev_pos = mpos if self._prev_pos is None else self._prev_pos
        prev_q = mq if self._prev_quat is None else self._prev_quat
        tol = 1e-12
        out_pos = _two_ball_clamp(pos, prev_pos, lim.max_speed * self.dt, mpos, lim.max_step,
                                  _lin_dist, _lin_interp, tol)
        if out_pos is None:
            return None, None, Fault("tracking", "the robot is "
                                     f"{_lin_dist(prev_pos, mpos) * 1e3:.1f} mm from the last "
                                     "command: it is not following")
        out_q = _two_ball_clamp(q, prev_q, lim.max_angular_speed * self.dt, mq, lim.max_rot_step,
                                quat_angle, quat_slerp, 1e-9)
        if out_q is None:
            return None, None, Fault("tracking", "the robot's orientation is "
                                     f"{quat_angle(prev_q, mq):.3f} rad from the last command: it "
                                     "is not following")
        if _lin_dist(out_pos, pos) > 1e-12 or quat_angle(out_q, q) > 1e-9:
            self.n_clamped += 1
        self._prev_pos = np.array(out_pos, dtype=float)
        self._prev_quat = np.array(out_q, dtype=float)
        return self._prev_pos.copy(), self._prev_quat.copy(), None
