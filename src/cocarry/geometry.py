"""Quaternion and rotation helpers for the whole project (quaternions [w, x, y, z], Hamilton
product, active rotations, base-frame vectors).

The one implementation is the compiled core's (:mod:`cocarry.core.quat`, through
:mod:`cocarry.control._math`, which converts the arguments):

>>> from cocarry.geometry import quat_mul, quat_to_mat, quat_to_rotvec, rotvec_to_quat
>>> q = rotvec_to_quat([0.0, 0.0, 0.5])          # 0.5 rad about z
>>> quat_to_rotvec(quat_mul(q, q))                # 1 rad about z
array([0., 0., 1.])
"""

from __future__ import annotations

from .control._math import (
    euler_xyz_to_quat,
    mat_to_quat,
    quat_conj,
    quat_mul,
    quat_to_euler_xyz,
    quat_to_mat,
    quat_to_rotvec,
    rotvec_to_quat,
)

__all__ = [
    "euler_xyz_to_quat",
    "mat_to_quat",
    "quat_conj",
    "quat_mul",
    "quat_to_euler_xyz",
    "quat_to_mat",
    "quat_to_rotvec",
    "rotvec_to_quat",
]
