"""Safety limits of the commanded compliant pose (all configurable); the computation is in
:mod:`cocarry.core.limits`.

:class:`SafetyLimits` (the *motion* limits of the admittance's output, used every cycle by
:class:`~cocarry.control.AdmittanceController`):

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
  manipulability ``w`` (set every cycle by the control stack) drops below ``w_threshold``.

(The real robot's *monitoring* rules — sensor range, stale readings, cycle overruns — are
:class:`cocarry.robot.rtde_safety.MonitorLimits`.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_vector, positive
from ..core import limits as core
from ..errors import CocarryError
from ..robot import ur10e_model as um

__all__ = ["SafetyLimits"]

_BITS = tuple(core.ACTIVE.items())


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
        self._state = None                 # the admittance state array, once a controller owns it

    def pack(self, p: np.ndarray) -> None:
        """Write these limits into a parameter array that extends
        :data:`cocarry.core.limits.LIMITS`."""
        L = core.LIMITS

        def opt(flag, key, value):
            L.set(p, flag, value is not None)
            L.set(p, key, 0.0 if value is None else value)

        opt("has_speed", "max_speed", self.max_speed)
        opt("has_angular_speed", "max_angular_speed", self.max_angular_speed)
        opt("has_acc", "max_acc", self.max_acceleration)
        opt("has_angular_acc", "max_angular_acc", self.max_angular_acceleration)
        L.set(p, "has_workspace", self.workspace_min is not None)
        if self.workspace_min is not None:
            L.set(p, "workspace_min", self.workspace_min)
            L.set(p, "workspace_max", self.workspace_max)
        L.set(p, "reach_center", self.reach_center)
        opt("has_reach", "reach_start", self.reach_start)
        L.set(p, "reach_max", self.reach_max)
        L.set(p, "reach_k_min", self.reach_stiffness_min)
        L.set(p, "reach_k_max", self.reach_stiffness_max)
        L.set(p, "reach_exponent", self.reach_exponent)
        opt("has_inner", "inner_start", self.inner_start)
        L.set(p, "inner_min", self.inner_min)
        opt("has_singular", "w_threshold", self.w_threshold)
        L.set(p, "singular_damping", self.singular_damping)
        L.set(p, "singular_rot_damping", self.singular_rot_damping)

    def _packed(self) -> np.ndarray:
        p = core.LIMITS.new()
        self.pack(p)
        return p

    @property
    def active(self) -> set[str]:
        """The limits that acted in the owning controller's last cycle (names of
        :data:`cocarry.core.limits.ACTIVE`)."""
        if self._state is None:
            return set()
        from ..core.admittance import STATE

        bits = int(STATE.get(self._state, "active"))
        return {name for name, bit in _BITS if bits & bit}

    def reach_stiffness(self, r: float) -> float:
        """Fig. 7.1: stiffness [N/m] at distance ``r`` [m] from the reach centre."""
        return float(core.reach_stiffness(self._packed(), float(r)))

    def inner_stiffness(self, rho: float) -> float:
        """Stiffness [N/m] at distance ``rho`` [m] from the base z axis."""
        return float(core.inner_stiffness(self._packed(), float(rho)))

    def reach_force(self, p) -> np.ndarray | None:
        """Restoring force [N] at the commanded position ``p`` (3,) — outer reach sphere and
        inner cylinder — or ``None`` when inactive."""
        f = np.zeros(3)
        bits = core.reach_force(self._packed(), as_vector(p, "p", 3), f)
        return f if bits else None
