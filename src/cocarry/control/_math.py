"""Small quaternion / matrix helpers for the 500 Hz path (numpy + MuJoCo's C quaternion ops).

Hand-written on purpose: scipy's ``Rotation`` costs tens of microseconds per call, these cost a
few; MuJoCo's ``mju_*`` functions are used where they exist.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .._validation import as_array
from ..errors import CocarryError


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, scalar-first."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_exp_half(omega: np.ndarray, dt: float) -> np.ndarray:
    """Eq. 4.4: exp(dt/2 * omega) = (cos|r|, r/|r| sin|r|), r = dt/2 omega (rotation dt*|omega|)."""
    r = 0.5 * dt * omega
    n = float(np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]))
    out = np.empty(4)
    if n < 1e-12:
        out[0] = 1.0
        out[1:] = r
    else:
        out[0] = np.cos(n)
        out[1:] = r * (np.sin(n) / n)
    return out


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion."""
    v = np.empty(3)
    qq = q if q[0] >= 0 else -q
    mujoco.mju_quat2Vel(v, qq, 1.0)
    return v


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_euler_xyz(q) -> np.ndarray:
    """Roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of quaternions (4,) or (n, 4) [rad]."""
    q = np.atleast_2d(q)
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    out = np.stack([roll, pitch, yaw], axis=1)
    return out[0] if out.shape[0] == 1 else out


def euler_xyz_to_quat(rpy) -> np.ndarray:
    """Quaternion [w, x, y, z] of roll-pitch-yaw angles (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def as_matrix3(value, name: str, *, positive_definite: bool = False,
               allow_indefinite: bool = False) -> np.ndarray:
    """A 3x3 parameter matrix from a scalar, a (3,) diagonal or a (3, 3) array.

    Symmetry is required. ``positive_definite`` requires eigenvalues > 0 (masses);
    otherwise eigenvalues >= 0 are required unless ``allow_indefinite`` (variable damping may
    go negative; the energy tank deals with it).
    """
    arr = as_array(value, name)
    if arr.ndim == 0:
        arr = np.eye(3) * float(arr)
    elif arr.shape == (3,):
        arr = np.diag(arr)
    elif arr.shape != (3, 3):
        raise CocarryError(f"{name}: expected a scalar, (3,) diagonal or (3, 3) matrix, "
                           f"got shape {arr.shape}")
    if not np.allclose(arr, arr.T, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise CocarryError(f"{name}: matrix must be symmetric")
    arr = 0.5 * (arr + arr.T)
    ev = np.linalg.eigvalsh(arr)
    if positive_definite and ev[0] <= 0:
        raise CocarryError(f"{name}: must be positive definite (eigenvalues {ev})")
    if not positive_definite and not allow_indefinite and ev[0] < 0:
        raise CocarryError(f"{name}: must be positive semi-definite (eigenvalues {ev})")
    return arr
