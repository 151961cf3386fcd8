"""Safety limits applied in the control path (all configurable).

:class:`SafetyLimits` is used by :class:`~cocarry.control.AdmittanceController` every cycle:

* TCP linear / angular **speed** (default 0.25 m/s for hand guiding, 1 rad/s) and
  **acceleration** (2.5 m/s^2, 5 rad/s^2) limits on the commanded compliant pose;
* a **workspace box** (base frame) the commanded position never leaves;
* **reachability stiffening** (thesis §7.1, Fig. 7.1): a radial virtual spring around the
  shoulder whose stiffness rises exponentially from ``reach_stiffness_min`` at ``reach_start`` to
  ``reach_stiffness_max`` at ``reach_max`` (hard radial clamp at ``reach_max``); it is the
  gradient of a potential, so it adds no energy;
* the same stiffening **inside a cylinder around the base z axis** (``inner_start`` ->
  ``inner_min``, the shoulder singularity where the wrist passes over the base), Fig. 7.1's
  ``r_d,min`` side;
* **singularity avoidance**: extra admittance damping that rises quadratically as the arm's
  manipulability ``w`` (set every cycle by the control stack) drops below ``w_threshold``, so the
  operator feels the arm become "heavy" near a singular pose and cannot push it fast into one;
  the IK adds manipulability-dependent DLS damping on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from ..robot import ur10e_model as um
from ._math import qconj_f, qexp_f, qmul_f, rotvec_f


@dataclass
class SafetyLimits:
    """Configurable limits (SI, base frame). ``None`` disables a limit."""

    max_speed: float | None = 0.25
    max_angular_speed: float | None = 1.0
    max_acceleration: float | None = 2.5
    max_angular_acceleration: float | None = 5.0
    workspace_min: np.ndarray | None = field(default_factory=lambda: np.array([-1.3, -1.3, 0.0]))
    workspace_max: np.ndarray | None = field(default_factory=lambda: np.array([1.3, 1.3, 1.5]))
    reach_center: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, um.DH_D[0]]))
    reach_start: float | None = 1.0
    reach_max: float = 1.2
    reach_stiffness_min: float = 0.0
    reach_stiffness_max: float = 3000.0
    reach_exponent: float = 5.0
    inner_start: float | None = 0.25       # cylinder around the base z axis (shoulder
    inner_min: float = 0.12                # singularity): stiffening from inner_start inwards
    w_threshold: float | None = 0.02
    singular_damping: float = 200.0         # extra N s/m at w = 0
    singular_rot_damping: float = 20.0      # extra N m s/rad at w = 0

    def __post_init__(self):
        for name in ("max_speed", "max_angular_speed", "max_acceleration",
                     "max_angular_acceleration", "reach_start", "w_threshold"):
            v = getattr(self, name)
            if v is not None:
                positive(v, name)
        for name in ("reach_max", "reach_exponent"):
            positive(getattr(self, name), name)
        for name in ("reach_stiffness_min", "reach_stiffness_max", "singular_damping",
                     "singular_rot_damping"):
            positive(getattr(self, name), name, allow_zero=True)
        if (self.workspace_min is None) != (self.workspace_max is None):
            raise CocarryError("workspace_min/workspace_max: give both or neither")
        if self.workspace_min is not None:
            self.workspace_min = as_vector(self.workspace_min, "workspace_min", 3)
            self.workspace_max = as_vector(self.workspace_max, "workspace_max", 3)
            if np.any(self.workspace_min >= self.workspace_max):
                raise CocarryError("workspace_min: must be < workspace_max on every axis")
        self.reach_center = as_vector(self.reach_center, "reach_center", 3)
        if self.reach_start is not None and self.reach_start >= self.reach_max:
            raise CocarryError("reach_start: must be < reach_max")
        if self.inner_start is not None:
            positive(self.inner_start, "inner_start")
            positive(self.inner_min, "inner_min", allow_zero=True)
            if self.inner_min >= self.inner_start:
                raise CocarryError("inner_min: must be < inner_start")
        self.manipulability = np.inf       # set by the control stack every cycle
        self._center = self.reach_center.tolist()
        if self.workspace_min is not None:
            self._wmin, self._wmax = self.workspace_min.tolist(), self.workspace_max.tolist()
        self.active: set[str] = set()      # limits that acted in the last cycle

    # -- virtual forces / damping (inputs to the admittance) ----------------------------------
    def _stiffness_profile(self, x: float) -> float:
        """Exponential rise from the minimum (x = 0) to the maximum stiffness (x = 1)."""
        x = min(1.0, x)
        b = self.reach_exponent
        return self.reach_stiffness_min + (self.reach_stiffness_max - self.reach_stiffness_min) * (
            math.expm1(b * x) / math.expm1(b))

    def reach_stiffness(self, r: float) -> float:
        """Fig. 7.1: stiffness [N/m] at distance ``r`` [m] from the reach centre."""
        if self.reach_start is None or r <= self.reach_start:
            return self.reach_stiffness_min
        return self._stiffness_profile((r - self.reach_start) / (self.reach_max - self.reach_start))

    def inner_stiffness(self, rho: float) -> float:
        """Stiffness [N/m] at distance ``rho`` [m] from the base z axis."""
        if self.inner_start is None or rho >= self.inner_start:
            return self.reach_stiffness_min
        span = self.inner_start - self.inner_min
        return self._stiffness_profile((self.inner_start - rho) / span)

    def _from_center(self, x, y, z):
        """Offset (dx, dy, dz) of a point from the reach centre and its length r [m]."""
        c = self._center
        dx, dy, dz = x - c[0], y - c[1], z - c[2]
        return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)

    def reach_force(self, p) -> list[float] | None:
        """Restoring force [N] at commanded position ``p`` (3 floats) — outer reach sphere and
        inner cylinder — or None when inactive. Both are gradients of potentials (conservative)."""
        x, y, z = p
        fx = fy = fz = 0.0
        active = False
        if self.reach_start is not None:
            dx, dy, dz, r = self._from_center(x, y, z)
            if r > self.reach_start:
                self.active.add("reach")
                g = -self.reach_stiffness(r) * (r - self.reach_start) / r
                fx, fy, fz = dx * g, dy * g, dz * g
                active = True
        if self.inner_start is not None:
            rho = math.sqrt(x * x + y * y)
            if rho < self.inner_start:
                self.active.add("reach_inner")
                g = self.inner_stiffness(rho) * (self.inner_start - rho) / max(rho, 1e-9)
                fx += x * g
                fy += y * g
                active = True
        if not active:
            return None
        return [fx, fy, fz]

    def singular_damping_gain(self) -> float:
        """Fraction in [0, 1] of the maximal singularity damping to add this cycle."""
        w = self.manipulability
        if self.w_threshold is None or not w < self.w_threshold:
            return 0.0
        self.active.add("singularity")
        s = 1.0 - max(w, 0.0) / self.w_threshold
        return s * s

    # -- limits on the command ----------------------------------------------------------------
    def _clamp_rate(self, vx, vy, vz, v_prev, dt, max_acc, max_speed, acc_name, speed_name):
        """Clamp the change of a velocity (3 floats) from ``v_prev`` to ``max_acc * dt`` and
        then its norm to ``max_speed`` (either may be None). Returns (vx, vy, vz, limited);
        the names of the limits that acted go to ``self.active``."""
        limited = False
        if max_acc is not None:
            ux, uy, uz = v_prev
            dx, dy, dz = vx - ux, vy - uy, vz - uz
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
            amax = max_acc * dt
            if n > amax:
                g = amax / n
                vx, vy, vz = ux + dx * g, uy + dy * g, uz + dz * g
                limited = True
                self.active.add(acc_name)
        if max_speed is not None:
            n = math.sqrt(vx * vx + vy * vy + vz * vz)
            if n > max_speed:
                g = max_speed / n
                vx, vy, vz = vx * g, vy * g, vz * g
                limited = True
                self.active.add(speed_name)
        return vx, vy, vz, limited

    def limit_translation(self, p_new, p_prev, v_prev, dt):
        """Clamp the command (acceleration, speed, workspace, reach). Returns (p, v, limited).

        Positions/velocities are 3-float sequences: this runs every 2 ms and numpy's per-call
        overhead dominates on 3-vectors.
        """
        inv = 1.0 / dt
        px, py, pz = p_new
        ox, oy, oz = p_prev
        vx, vy, vz, limited = self._clamp_rate(
            (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv, v_prev, dt,
            self.max_acceleration, self.max_speed, "acceleration", "speed")
        if limited:
            px, py, pz = ox + vx * dt, oy + vy * dt, oz + vz * dt
        if self.workspace_min is not None:
            lo, hi = self._wmin, self._wmax
            cx = min(max(px, lo[0]), hi[0])
            cy = min(max(py, lo[1]), hi[1])
            cz = min(max(pz, lo[2]), hi[2])
            if cx != px or cy != py or cz != pz:
                self.active.add("workspace")
                limited = True
                px, py, pz = cx, cy, cz
                vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
        if self.reach_start is not None:
            dx, dy, dz, r = self._from_center(px, py, pz)
            if r > self.reach_max:
                self.active.add("reach_clamp")
                limited = True
                g = self.reach_max / r
                c = self._center
                px, py, pz = c[0] + dx * g, c[1] + dy * g, c[2] + dz * g
                vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
        if self.inner_start is not None:
            rho = math.sqrt(px * px + py * py)
            if rho < self.inner_min:
                self.active.add("reach_inner_clamp")
                limited = True
                if rho < 1e-9:
                    px, py = self.inner_min, 0.0
                else:
                    g = self.inner_min / rho
                    px, py = px * g, py * g
                vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
        return [px, py, pz], [vx, vy, vz], limited

    def limit_rotation(self, q_new, q_prev, w_prev, dt):
        """Clamp angular acceleration and speed of the commanded orientation (4-float
        quaternions, 3-float angular velocity). Returns (q, w, limited)."""
        w = [x / dt for x in rotvec_f(qmul_f(q_new, qconj_f(q_prev)))]
        if self.max_angular_speed is None and self.max_angular_acceleration is None:
            return q_new, w, False
        wx, wy, wz, limited = self._clamp_rate(
            w[0], w[1], w[2], w_prev, dt, self.max_angular_acceleration,
            self.max_angular_speed, "angular_acceleration", "angular_speed")
        if not limited:
            return q_new, w, False
        w = [wx, wy, wz]
        q = qmul_f(qexp_f(w, dt), q_prev)
        n = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        return [x * n for x in q], w, True
