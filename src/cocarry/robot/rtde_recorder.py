"""Recording robot states into a :class:`~cocarry.trajectories.Trajectory` (``cocarry record``).

The thesis recorder (§3.1) saved the TCP pose, the joint angles and the force — rotated into the
TCP frame — without timestamps. :class:`Recording` keeps every signal with the controller's
timestamp:

=====================  ==========================================================  =========
Trajectory field       content                                                     frame
=====================  ==========================================================  =========
``t``                  controller timestamp minus the first one [s]
``position``           TCP position [m]                                            base
``orientation``        TCP orientation, quaternion ``[w, x, y, z]``                base
``force``/``torque``   ``getActualTCPForce`` [N], [N·m] (at the TCP)               base axes
``joints``             joint angles [rad]
extras ``qd1..qd6``    joint speeds [rad/s]
extras ``fx_tcp..``    the same wrench in TCP-frame axes (what the thesis saved)   TCP axes
extras ``rx, ry, rz``  the TCP orientation as UR's rotation vector [rad]           base
extras ``t_robot``     raw controller timestamp (time since controller boot) [s]
=====================  ==========================================================  =========

A sample whose timestamp did not advance (read twice within one controller period) is skipped,
so ``t`` is strictly increasing.
"""

from __future__ import annotations

import numpy as np

from ..errors import CocarryError
from ..trajectories import Trajectory
from .backend import RobotState

__all__ = ["Recording"]


class Recording:
    """Accumulates :class:`~cocarry.robot.backend.RobotState` samples (cheap per sample: the frame
    conversions are done once, vectorised, in :meth:`to_trajectory`)."""

    def __init__(self):
        self._rows: list[np.ndarray] = []
        self._last_t = -np.inf
        self.n_skipped = 0
        """Samples dropped because their timestamp did not advance."""

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, state: RobotState) -> bool:
        """Append a sample; returns ``False`` (and skips it) if its timestamp did not advance."""
        t = float(state.t)
        if not t > self._last_t:
            self.n_skipped += 1
            return False
        self._last_t = t
        self._rows.append(np.concatenate([[t], state.tcp_position, state.tcp_quat, state.wrench,
                                          state.q, state.qd]))
        return True

    def to_trajectory(self, meta: dict | None = None) -> Trajectory:
        """The recording as a :class:`Trajectory` (see the module docstring for the columns)."""
        if len(self._rows) < 2:
            raise CocarryError(f"recording has {len(self._rows)} sample(s); need at least 2")
        from scipy.spatial.transform import Rotation  # vectorised, once per recording

        a = np.vstack(self._rows)
        t_robot = a[:, 0]
        pos, quat, wrench, q, qd = a[:, 1:4], a[:, 4:8], a[:, 8:14], a[:, 14:20], a[:, 20:26]
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        rot = Rotation.from_quat(np.column_stack([quat[:, 1:], quat[:, 0]]))
        f_tcp = rot.inv().apply(wrench[:, :3])
        tau_tcp = rot.inv().apply(wrench[:, 3:])
        rotvec = rot.as_rotvec()
        extras = {f"qd{i + 1}": qd[:, i] for i in range(6)}
        for i, ax in enumerate("xyz"):
            extras[f"f{ax}_tcp"] = f_tcp[:, i]
        for i, ax in enumerate("xyz"):
            extras[f"t{ax}_tcp"] = tau_tcp[:, i]
        for i, ax in enumerate("xyz"):
            extras[f"r{ax}"] = rotvec[:, i]
        extras["t_robot"] = t_robot
        info = {"frames": {"position": "base", "orientation": "base, [w,x,y,z]",
                           "force/torque": "at the TCP, base-frame axes (getActualTCPForce)",
                           "f*_tcp/t*_tcp": "at the TCP, TCP-frame axes"},
                "n_skipped_duplicate_timestamps": self.n_skipped}
        info.update(meta or {})
        return Trajectory(t=t_robot - t_robot[0], position=pos, orientation=quat,
                          force=wrench[:, :3], torque=wrench[:, 3:], joints=q, extras=extras,
                          meta=info)
