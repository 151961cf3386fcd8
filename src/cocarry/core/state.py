"""The robot state every cycle starts from, as a flat array: the fields of
:class:`cocarry.robot.backend.RobotState` (all base frame, SI)."""

from __future__ import annotations

from .layout import Layout

__all__ = ["ROBOT_STATE"]

ROBOT_STATE = Layout("robot.state", t=1, q=6, qd=6, tcp_position=3, tcp_quat=4, wrench=6)
"""``t`` controller time [s]; ``q``, ``qd`` joint angles [rad] and speeds [rad/s];
``tcp_position`` [m] and ``tcp_quat`` ``[w, x, y, z]`` of the TCP; ``wrench`` the external
wrench on the tool at the TCP ``[fx, fy, fz, tx, ty, tz]`` [N, N·m]."""
