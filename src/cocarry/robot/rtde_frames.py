"""Rotation helpers for the RTDE boundary (UR rotation vectors <-> quaternions ``[w, x, y, z]``).

UR controllers express orientations as rotation vectors (axis · angle, radians); the rest of
cocarry uses unit quaternions ``[w, x, y, z]``. These conversions are done **only** where data
enters or leaves :mod:`cocarry.robot.rtde_backend`.

They are hand-written (a few lines of numpy each) rather than calls to
``scipy.spatial.transform.Rotation`` because they run every 2 ms cycle on single samples, where
building a ``Rotation`` object costs tens of microseconds (docs/architecture.md: the 500 Hz path
never calls scipy's ``Rotation`` per sample). The tests check them against scipy.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import quat_to_mat as _quat_to_mat
from ..geometry import rotvec_to_quat as _rotvec_to_quat

__all__ = [
    "quat_angle",
    "quat_slerp",
    "quat_to_matrix",
    "quat_to_rotvec",
    "rotvec_to_quat",
    "wrench_base_to_tcp",
]

_SMALL = 1e-12


def rotvec_to_quat(rotvec) -> np.ndarray:
    """UR rotation vector ``(3,)`` [rad] -> unit quaternion ``[w, x, y, z]`` (``w >= 0``).

    The project's one conversion (:func:`cocarry.geometry.rotvec_to_quat`), with the sign fixed so
    that ``w >= 0`` for rotation vectors longer than pi."""
    q = _rotvec_to_quat(np.asarray(rotvec, dtype=float))
    return -q if q[0] < 0 else q


def quat_to_rotvec(quat, near=None) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` -> UR rotation vector ``(3,)`` with angle in ``[0, pi]``.

    ``near``: a reference rotation vector (e.g. the robot's last reported one). Near an angle of
    pi, ``θ·u`` and ``(θ − 2π)·u`` are the same rotation but far apart as vectors; the one closer
    to ``near`` is returned, so a tool pointing straight down does not flip its rotation vector
    between cycles."""
    q = np.asarray(quat, dtype=float)
    n = math.sqrt(float(q @ q))
    w, x, y, z = (q / n) if n > _SMALL else (1.0, 0.0, 0.0, 0.0)
    if w < 0:  # same rotation, shortest angle
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)
    # angle/sin(angle/2), with its Taylor series near 0
    k = angle / s if s > 1e-8 else 2.0 + s * s / 3.0
    r = np.array([k * x, k * y, k * z])
    if near is not None and angle > 1e-8:
        alt = r * ((angle - 2.0 * math.pi) / angle)
        ref = np.asarray(near, dtype=float)
        if np.sum((alt - ref) ** 2) < np.sum((r - ref) ** 2):
            return alt
    return r


def quat_to_matrix(quat) -> np.ndarray:
    """Rotation matrix ``(3, 3)`` of a quaternion ``[w, x, y, z]`` (TCP to base coordinates);
    the quaternion is normalised first (:func:`cocarry.geometry.quat_to_mat`)."""
    q = np.asarray(quat, dtype=float)
    return _quat_to_mat(q / np.linalg.norm(q))


def quat_angle(qa, qb) -> float:
    """Angle [rad] of the rotation between two unit quaternions (in ``[0, pi]``)."""
    # angle of the relative rotation conj(qa)·qb from atan2(|vector part|, |scalar part|), which
    # unlike acos(|qa·qb|) stays accurate for tiny angles
    aw, ax, ay, az = qa
    bw, bx, by, bz = qb
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def quat_slerp(qa, qb, s: float) -> np.ndarray:
    """Spherical interpolation from ``qa`` (``s=0``) to ``qb`` (``s=1``) along the short arc."""
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    d = float(np.dot(qa, qb))
    if d < 0:
        qb, d = -qb, -d
    if d > 1.0 - 1e-12:
        q = qa + s * (qb - qa)
    else:
        theta = math.acos(d)
        sin_t = math.sin(theta)
        q = (math.sin((1 - s) * theta) * qa + math.sin(s * theta) * qb) / sin_t
    return q / np.linalg.norm(q)


def wrench_base_to_tcp(wrench_base, tcp_quat) -> np.ndarray:
    """Express a wrench measured at the TCP in base-frame axes (``getActualTCPForce``) in the TCP
    frame's axes: ``f_tcp = Rᵀ f_base``, ``τ_tcp = Rᵀ τ_base`` with ``R`` the TCP orientation in the
    base frame. (The reference point stays the TCP; only the axes change.)"""
    w = np.asarray(wrench_base, dtype=float)
    rt = quat_to_matrix(tcp_quat).T
    return np.concatenate([rt @ w[:3], rt @ w[3:6]])
