"""Safety limits applied in the control path (all configurable).

:class:`SafetyLimits` is used by :class:`~cocarry.control.AdmittanceController` every cycle:

* TCP linear / angular **speed** (default 0.25 m/s for hand guiding, 1 rad/s) and
  **acceleration** (2.5 m/s^2, 5 rad/s^2) limits on the commanded compliant pose;
* a **workspace box** (base frame) the commanded position never leaves;
* **reachability stiffening** (thesis §7.1, Fig. 7.1): a radial virtual spring around the
  shoulder whose stiffness rises exponentially from ``reach_stiffness_min`` at ``reach_start`` to
  ``reach_stiffness_max`` at ``reach_max`` (hard radial clamp at ``reach_max``); it is the
  gradient of a potential, so it adds no energy;
* **singularity avoidance**: extra admittance damping that rises quadratically as the arm's
  manipulability ``w`` (set every cycle by the control stack) drops below ``w_threshold``, so the
  operator feels the arm become "heavy" near a singular pose and cannot push it fast into one;
  the IK adds manipulability-dependent DLS damping on top.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from ..robot import ur10e_model as um
from ._math import quat_conj, quat_exp_half, quat_mul, quat_to_rotvec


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
        self.manipulability = np.inf       # set by the control stack every cycle
        self.active: set[str] = set()      # limits that acted in the last cycle

    # -- virtual forces / damping (inputs to the admittance) ----------------------------------
    def reach_stiffness(self, r: float) -> float:
        """Fig. 7.1: stiffness [N/m] at distance ``r`` [m] from the reach centre."""
        if self.reach_start is None or r <= self.reach_start:
            return self.reach_stiffness_min
        x = min(1.0, (r - self.reach_start) / (self.reach_max - self.reach_start))
        b = self.reach_exponent
        return self.reach_stiffness_min + (self.reach_stiffness_max - self.reach_stiffness_min) * (
            np.expm1(b * x) / np.expm1(b))

    def reach_force(self, p: np.ndarray) -> np.ndarray | None:
        """Radial restoring force [N] at commanded position ``p``, or None when inactive."""
        if self.reach_start is None:
            return None
        d = p - self.reach_center
        r = float(np.sqrt(d @ d))
        if r <= self.reach_start:
            return None
        self.active.add("reach")
        return d * (-self.reach_stiffness(r) * (r - self.reach_start) / r)

    def singular_damping_gain(self) -> float:
        """Fraction in [0, 1] of the maximal singularity damping to add this cycle."""
        w = self.manipulability
        if self.w_threshold is None or not w < self.w_threshold:
            return 0.0
        self.active.add("singularity")
        s = 1.0 - max(w, 0.0) / self.w_threshold
        return s * s

    # -- limits on the command ----------------------------------------------------------------
    def limit_translation(self, p_new, p_prev, v_prev, dt):
        """Clamp the command (acceleration, speed, workspace, reach). Returns (p, v, limited)."""
        v = (p_new - p_prev) / dt
        limited = False
        if self.max_acceleration is not None:
            dv = v - v_prev
            n = float(np.sqrt(dv @ dv))
            amax = self.max_acceleration * dt
            if n > amax:
                v = v_prev + dv * (amax / n)
                limited = True
                self.active.add("acceleration")
        if self.max_speed is not None:
            n = float(np.sqrt(v @ v))
            if n > self.max_speed:
                v = v * (self.max_speed / n)
                limited = True
                self.active.add("speed")
        p = p_prev + v * dt
        if self.workspace_min is not None:
            pc = np.minimum(np.maximum(p, self.workspace_min), self.workspace_max)
            if not np.array_equal(pc, p):
                self.active.add("workspace")
                limited = True
                p = pc
                v = (p - p_prev) / dt
        if self.reach_start is not None:
            d = p - self.reach_center
            r = float(np.sqrt(d @ d))
            if r > self.reach_max:
                self.active.add("reach_clamp")
                limited = True
                p = self.reach_center + d * (self.reach_max / r)
                v = (p - p_prev) / dt
        return p, v, limited

    def limit_rotation(self, q_new, q_prev, w_prev, dt):
        """Clamp angular acceleration and speed of the commanded orientation."""
        if self.max_angular_speed is None and self.max_angular_acceleration is None:
            return q_new, quat_to_rotvec(quat_mul(q_new, quat_conj(q_prev))) / dt, False
        w = quat_to_rotvec(quat_mul(q_new, quat_conj(q_prev))) / dt
        limited = False
        if self.max_angular_acceleration is not None:
            dw = w - w_prev
            n = float(np.sqrt(dw @ dw))
            amax = self.max_angular_acceleration * dt
            if n > amax:
                w = w_prev + dw * (amax / n)
                limited = True
                self.active.add("angular_acceleration")
        if self.max_angular_speed is not None:
            n = float(np.sqrt(w @ w))
            if n > self.max_angular_speed:
                w = w * (self.max_angular_speed / n)
                limited = True
                self.active.add("angular_speed")
        if not limited:
            return q_new, w, False
        q = quat_mul(quat_exp_half(w, dt), q_prev)
        q /= np.sqrt(q @ q)
        return q, w, True
