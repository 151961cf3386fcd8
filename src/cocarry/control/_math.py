"""Quaternion and 3x3 parameter helpers for the Python side.

The quaternion functions are the core's (:mod:`cocarry.core.quat`, compiled, callable from
Python); :mod:`cocarry.geometry` re-exports the public ones (quaternions are [w, x, y, z],
Hamilton convention, active rotations). Here: their argument conversion, the vectorised Euler
angles for plots, and the validation of admittance parameter matrices.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_array
from ..core import quat as _q
from ..errors import CocarryError


def _f4(q) -> np.ndarray:
    return np.array(q, dtype=float).reshape(4)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a * b, scalar-first."""
    return _q.quat_mul(_f4(a), _f4(b))


def quat_conj(q) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return _q.quat_conj(_f4(q))


def quat_to_mat(q) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion [w, x, y, z]."""
    return _q.quat_to_mat(_f4(q))


def mat_to_quat(R) -> np.ndarray:
    """Unit quaternion [w, x, y, z] (w >= 0) of a (3, 3) rotation matrix."""
    return _q.mat_to_quat(np.array(R, dtype=float).reshape(3, 3))


def quat_to_rotvec(q) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion."""
    return _q.quat_to_rotvec(_f4(q))


def rotvec_to_quat(r) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a rotation vector ``r`` (axis * angle) [rad]."""
    return _q.rotvec_to_quat(np.array(r, dtype=float).reshape(3))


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
