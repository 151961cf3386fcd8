"""Quaternions and small rotations, compiled: the project's one implementation.

Quaternions are ``[w, x, y, z]`` (scalar first, Hamilton convention, active rotations), as
``(4,)`` float64 arrays; rotation matrices ``(3, 3)``; rotation vectors (axis · angle) ``(3,)``.
Every function returns a new array and also works from plain Python (``cocarry.geometry``
re-exports them).

Hand-written on purpose: scipy's ``Rotation`` costs tens of microseconds per call and cannot be
called from compiled code; these are a few multiplications.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit

__all__ = ["mat_to_quat", "quat_conj", "quat_exp", "quat_mul", "quat_normalize",
           "quat_to_mat", "quat_to_rotvec", "rotvec_to_quat"]


@jit
def quat_mul(a, b):
    """Hamilton product ``a * b``."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@jit
def quat_conj(q):
    """The conjugate (the inverse of a unit quaternion)."""
    out = np.empty(4)
    out[0] = q[0]
    out[1] = -q[1]
    out[2] = -q[2]
    out[3] = -q[3]
    return out


@jit
def quat_normalize(q):
    """``q / |q|`` (the identity for a zero or non-finite norm is the caller's business: this
    returns NaNs then)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q / n


@jit
def quat_exp(w, dt):
    """Unit quaternion of the rotation by ``dt · |w|`` about ``w`` (thesis eq. 4.4's
    ``exp(dt/2 w)``)."""
    rx, ry, rz = 0.5 * dt * w[0], 0.5 * dt * w[1], 0.5 * dt * w[2]
    n = math.sqrt(rx * rx + ry * ry + rz * rz)
    out = np.empty(4)
    if n < 1e-12:
        out[0], out[1], out[2], out[3] = 1.0, rx, ry, rz
        return out
    s = math.sin(n) / n
    out[0], out[1], out[2], out[3] = math.cos(n), rx * s, ry * s, rz * s
    return out


@jit
def quat_to_rotvec(q):
    """Rotation vector (angle in ``[0, π]``) of a unit quaternion."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    out = np.empty(3)
    if s < 1e-12:
        out[0], out[1], out[2] = 2.0 * x, 2.0 * y, 2.0 * z
        return out
    g = 2.0 * math.atan2(s, w) / s
    out[0], out[1], out[2] = x * g, y * g, z * g
    return out


@jit
def rotvec_to_quat(r):
    """Unit quaternion of a rotation vector ``r`` (axis · angle) [rad]."""
    return quat_exp(r, 1.0)


@jit
def quat_to_mat(q):
    """Rotation matrix of a unit quaternion."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@jit
def mat_to_quat(R):
    """Unit quaternion (``w >= 0``) of a rotation matrix (Shepperd's method: the largest of
    ``w, x, y, z`` is computed from the diagonal, the others from off-diagonal sums)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if t > 0.0:
        s = 2.0 * math.sqrt(t + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q = -q
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q / n
