"""Small quaternion / matrix helpers for the 500 Hz path (numpy + MuJoCo's C quaternion ops).

The project's one home of these helpers; :mod:`cocarry.geometry` re-exports the public ones
(quaternions are [w, x, y, z], Hamilton convention, active rotations).

Hand-written on purpose: scipy's ``Rotation`` costs tens of microseconds per call, these cost a
few; MuJoCo's ``mju_*`` functions are used where they exist.
"""

from __future__ import annotations

import math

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
    """Conjugate (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion [w, x, y, z]."""
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a (3, 3) rotation matrix."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion."""
    v = np.empty(3)
    qq = q if q[0] >= 0 else -q
    mujoco.mju_quat2Vel(v, qq, 1.0)
    return v


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a rotation vector ``r`` (axis * angle) [rad]."""
    return np.array(qexp_f(np.asarray(r, dtype=float).tolist(), 1.0))   # angle dt*|r|


# --- plain-float versions (lists/tuples of floats) for the 500 Hz path -----------------------
def qmul_f(a, b) -> list[float]:
    """Hamilton product of two 4-float quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]


def qconj_f(q) -> list[float]:
    return [q[0], -q[1], -q[2], -q[3]]


def qexp_f(omega, dt: float) -> list[float]:
    """Eq. 4.4 on floats: rotation by dt*|omega| about omega."""
    rx, ry, rz = 0.5 * dt * omega[0], 0.5 * dt * omega[1], 0.5 * dt * omega[2]
    n = math.sqrt(rx * rx + ry * ry + rz * rz)
    if n < 1e-12:
        return [1.0, rx, ry, rz]
    s = math.sin(n) / n
    return [math.cos(n), rx * s, ry * s, rz * s]


def rotvec_f(q) -> list[float]:
    """Rotation vector (angle in [0, pi]) of a 4-float unit quaternion."""
    w, x, y, z = q
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return [2.0 * x, 2.0 * y, 2.0 * z]
    g = 2.0 * math.atan2(s, w) / s
    return [x * g, y * g, z * g]


def diag_or_none(M: np.ndarray):
    """The diagonal of a 3x3 matrix as a float list if it is diagonal, else None."""
    if M[0, 1] == 0.0 and M[0, 2] == 0.0 and M[1, 2] == 0.0 and M[1, 0] == 0.0 and \
            M[2, 0] == 0.0 and M[2, 1] == 0.0:
        return [float(M[0, 0]), float(M[1, 1]), float(M[2, 2])]
    return None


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
    if isinstance(value, (float, int)):                      # fast path: isotropic
        v = float(value)
        if not math.isfinite(v) or (positive_definite and v <= 0) or \
                (not positive_definite and not allow_indefinite and v < 0):
            kind = "positive" if positive_definite else "finite and >= 0"
            if allow_indefinite:
                kind = "finite"
            raise CocarryError(f"{name}: must be {kind}, got {value!r}")
        return np.diag((v, v, v))
    arr = as_array(value, name)
    if arr.ndim <= 1 and arr.size in (1, 3) and (arr.ndim == 1 or arr.size == 1):
        # scalar or diagonal: the eigenvalues are the entries (fast path, used every cycle)
        d = np.broadcast_to(arr.reshape(-1), (3,))
        lo = float(d.min())
        if positive_definite and lo <= 0:
            raise CocarryError(f"{name}: must be positive definite (diagonal {d})")
        if not positive_definite and not allow_indefinite and lo < 0:
            raise CocarryError(f"{name}: must be positive semi-definite (diagonal {d})")
        return np.diag(d)
    if arr.shape != (3, 3):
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
