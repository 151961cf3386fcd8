"""The robot-backend interface: one contract for the MuJoCo simulation and the real UR10e.

The co-carrying pipeline (:mod:`cocarry.system`) talks only to a :class:`RobotBackend`. The
simulation backend runs IK → joint PD with gravity compensation → MuJoCo behind
:meth:`RobotBackend.command_pose` / :meth:`RobotBackend.wait_period`; the RTDE backend sends
``servoL`` and lets the robot's own controller do the rest (thesis ch. 5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["RobotBackend", "RobotState"]


@dataclass
class RobotState:
    """One reading of the robot, all in the **base** frame.

    Attributes
    ----------
    t: controller timestamp [s] (simulation time, or RTDE ``getTimestamp()``)
    q: ``(6,)`` joint angles [rad]
    qd: ``(6,)`` joint speeds [rad/s]
    tcp_position: ``(3,)`` TCP position [m]
    tcp_quat: ``(4,)`` TCP orientation ``[w, x, y, z]``
    wrench: ``(6,)`` ``[fx, fy, fz, tx, ty, tz]`` measured at the TCP [N, N·m], raw (payload not
        compensated)
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    tcp_position: np.ndarray
    tcp_quat: np.ndarray
    wrench: np.ndarray


@runtime_checkable
class RobotBackend(Protocol):
    """What the 500 Hz loop needs from a robot (simulated or real)."""

    dt: float
    """Cycle period [s] (0.002 for the UR10e's RTDE)."""

    def start(self) -> RobotState:
        """Connect or reset, zero the force/torque sensor, and return the first state."""
        ...

    def read(self) -> RobotState:
        """The newest state."""
        ...

    def command_pose(self, position: np.ndarray, quat: np.ndarray) -> None:
        """Command the compliant TCP pose (base frame, quaternion ``[w, x, y, z]``)."""
        ...

    def wait_period(self) -> None:
        """Finish the cycle: advance the simulation by ``dt`` or wait for the real-time period."""
        ...

    def stop(self) -> None:
        """Stop the robot safely. Idempotent; must be safe to call from any state."""
        ...
