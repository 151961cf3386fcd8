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

**Streaming.** With ``stream=PATH`` every sample is also appended to ``PATH`` as it is taken, in
the project CSV format (``t,x,y,z,fx,fy,fz,qw,qx,qy,qz,tx,ty,tz,q1..q6,qd1..qd6,t_robot``; the
TCP-frame and rotation-vector columns are computed only for the final file), written in whole
lines at least every :data:`FLUSH_EVERY` seconds of samples, so that a crash, ``kill -9`` or a
power cut loses at most that much. The file is created by the constructor, which fails with a
one-line :class:`~cocarry.errors.CocarryError` when it cannot be written — before anything is
recorded. :func:`cocarry.trajectories.read_csv` reads it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import CocarryError, OutputError
from ..trajectories import Trajectory
from .backend import RobotState

__all__ = ["FLUSH_EVERY", "STREAM_COLUMNS", "Recording"]

FLUSH_EVERY = 0.25
"""Seconds of samples between two appends to the stream file."""
STREAM_COLUMNS = ("t", "x", "y", "z", "fx", "fy", "fz", "qw", "qx", "qy", "qz", "tx", "ty", "tz",
                  *(f"q{i}" for i in range(1, 7)), *(f"qd{i}" for i in range(1, 7)), "t_robot")


class Recording:
    """Accumulates :class:`~cocarry.robot.backend.RobotState` samples (cheap per sample: the frame
    conversions are done once, vectorised, in :meth:`to_trajectory`)."""

    def __init__(self, stream: str | Path | None = None):
        self._rows: list[np.ndarray] = []
        self._last_t = -np.inf
        self.n_skipped = 0
        """Samples dropped because their timestamp did not advance."""
        self.stream = None if stream is None else Path(stream)
        self._fd = None
        self._pending: list[str] = []
        self._t_flushed = -np.inf
        if self.stream is not None:
            try:
                self._fd = os.open(self.stream, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.write(self._fd, (",".join(STREAM_COLUMNS) + "\n").encode())
            except OSError as exc:
                raise OutputError(f"cannot write the recording to {self.stream}: "
                                   f"{exc.strerror or exc}") from None

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, state: RobotState) -> bool:
        """Append a sample; returns ``False`` (and skips it) if its timestamp did not advance."""
        t = float(state.t)
        if not t > self._last_t:
            self.n_skipped += 1
            return False
        self._last_t = t
        row = np.concatenate([[t], state.tcp_position, state.tcp_quat, state.wrench, state.q,
                              state.qd])
        self._rows.append(row)
        if self._fd is not None:
            t0 = self._rows[0][0]
            vals = [t - t0, *row[1:4], *row[8:11], *row[4:8], *row[11:14], *row[14:26], t]
            self._pending.append(",".join(map(repr, map(float, vals))))
            if t - self._t_flushed >= FLUSH_EVERY:
                self.flush()
        return True

    def flush(self) -> None:
        """Append the samples not yet on disk to the stream file (whole lines, one write)."""
        if self._fd is None or not self._pending:
            return
        data = ("\n".join(self._pending) + "\n").encode()
        self._pending.clear()
        self._t_flushed = self._last_t
        while data:
            n = os.write(self._fd, data)
            data = data[n:]

    def close(self, remove: bool = False) -> None:
        """Flush and close the stream file; ``remove`` deletes it (the recording was saved)."""
        if self._fd is None:
            return
        try:
            self.flush()
        finally:
            os.close(self._fd)
            self._fd = None
        if remove:
            self.stream.unlink(missing_ok=True)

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
