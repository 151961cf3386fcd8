"""Serial-chain kinematics and the damped-least-squares IK loop of the UR10e, compiled.

Why hand-written: MuJoCo computes the same forward kinematics and site Jacobian, but one IK
solve in the 2 ms loop needs ~15 calls of them plus 6x6 algebra; here the whole Newton loop is
one compiled call (≈ 2 µs). The chain (:data:`CHAIN`) is *read from the compiled MuJoCo model*
(body offsets, hinge axes and anchors, joint reference angles, the target site's offset, by
:func:`cocarry.robot._chain.chain_from_model`), so it is the model's kinematics, not a second
description of the robot; a test checks pose and Jacobian against ``mj_kinematics`` /
``mj_jacSite`` to round-off.

The algorithm is the one documented on :class:`cocarry.robot.kinematics.IKSolver`.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit
from .layout import Layout
from .quat import mat_to_quat
from .small import lstsq

__all__ = ["CHAIN", "fk", "ik_solve"]

CHAIN = Layout("ik.chain", pre_R=(6, 3, 3), pre_p=(6, 3), axis=(6, 3), anchor=(6, 3), q0=6,
               site_R=(3, 3), site_p=3)
"""A 6-hinge chain: ``pre_R[i], pre_p[i]`` the fixed transform from joint body ``i-1`` (the base
for ``i = 0``) to joint body ``i`` at zero angle; ``axis[i], anchor[i]`` the hinge axis and
anchor in body ``i``; ``q0[i]`` the joint's reference angle (MuJoCo ``qpos0``); ``site_R,
site_p`` the fixed transform from the last joint body to the site."""

_C = CHAIN.ix
_EPS = float(np.finfo(float).eps)   # a compile-time constant


@jit
def _fk(q, chain, zw, pw, R_out, p_out):
    """Site pose (R_out, p_out) and world hinge axes ``zw`` / anchors ``pw`` at ``q``."""
    pre_R = chain[_C.pre_R].reshape((6, 3, 3))
    pre_p = chain[_C.pre_p].reshape((6, 3))
    axis = chain[_C.axis].reshape((6, 3))
    anchor = chain[_C.anchor].reshape((6, 3))
    q0 = chain[_C.q0]
    site_R = chain[_C.site_R].reshape((3, 3))
    site_p = chain[_C.site_p]
    R = np.eye(3)
    p = np.zeros(3)
    Rn = np.empty((3, 3))
    Rj = np.empty((3, 3))
    for i in range(6):
        # body frame at zero angle: T = T_prev * pre_i
        for r in range(3):
            p[r] = p[r] + R[r, 0] * pre_p[i, 0] + R[r, 1] * pre_p[i, 1] + R[r, 2] * pre_p[i, 2]
        for r in range(3):
            for c in range(3):
                Rn[r, c] = R[r, 0] * pre_R[i, 0, c] + R[r, 1] * pre_R[i, 1, c] \
                    + R[r, 2] * pre_R[i, 2, c]
        # hinge: rotate about the axis through the anchor (both in body i)
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        th = q[i] - q0[i]
        c, s = math.cos(th), math.sin(th)
        v = 1.0 - c
        Rj[0, 0] = c + ax * ax * v
        Rj[0, 1] = ax * ay * v - az * s
        Rj[0, 2] = ax * az * v + ay * s
        Rj[1, 0] = ay * ax * v + az * s
        Rj[1, 1] = c + ay * ay * v
        Rj[1, 2] = ay * az * v - ax * s
        Rj[2, 0] = az * ax * v - ay * s
        Rj[2, 1] = az * ay * v + ax * s
        Rj[2, 2] = c + az * az * v
        a0, a1, a2 = anchor[i, 0], anchor[i, 1], anchor[i, 2]
        # world anchor and axis (unchanged by the rotation about them)
        for r in range(3):
            pw[i, r] = p[r] + Rn[r, 0] * a0 + Rn[r, 1] * a1 + Rn[r, 2] * a2
            zw[i, r] = Rn[r, 0] * ax + Rn[r, 1] * ay + Rn[r, 2] * az
        # local translation of the hinge: a - Rj a
        t0 = a0 - (Rj[0, 0] * a0 + Rj[0, 1] * a1 + Rj[0, 2] * a2)
        t1 = a1 - (Rj[1, 0] * a0 + Rj[1, 1] * a1 + Rj[1, 2] * a2)
        t2 = a2 - (Rj[2, 0] * a0 + Rj[2, 1] * a1 + Rj[2, 2] * a2)
        for r in range(3):
            p[r] = p[r] + Rn[r, 0] * t0 + Rn[r, 1] * t1 + Rn[r, 2] * t2
        for r in range(3):
            for cc in range(3):
                R[r, cc] = Rn[r, 0] * Rj[0, cc] + Rn[r, 1] * Rj[1, cc] + Rn[r, 2] * Rj[2, cc]
    for r in range(3):
        p_out[r] = p[r] + R[r, 0] * site_p[0] + R[r, 1] * site_p[1] + R[r, 2] * site_p[2]
        for cc in range(3):
            R_out[r, cc] = R[r, 0] * site_R[0, cc] + R[r, 1] * site_R[1, cc] \
                + R[r, 2] * site_R[2, cc]


@jit
def _jacobian(zw, pw, p_site, J):
    """Geometric Jacobian [linear; angular] of the site point from world axes and anchors."""
    for i in range(6):
        dx = p_site[0] - pw[i, 0]
        dy = p_site[1] - pw[i, 1]
        dz = p_site[2] - pw[i, 2]
        zx, zy, zz = zw[i, 0], zw[i, 1], zw[i, 2]
        J[0, i] = zy * dz - zz * dy
        J[1, i] = zz * dx - zx * dz
        J[2, i] = zx * dy - zy * dx
        J[3, i] = zx
        J[4, i] = zy
        J[5, i] = zz


@jit
def _cholesky(A, L):
    """Lower Cholesky factor of the symmetric 6x6 ``A`` into ``L``; False if not PD."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    return True


@jit
def _chol_solve(L, b, y):
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]


@jit
def _jjt(J, A):
    """A = J J^T (6x6)."""
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += J[i, k] * J[j, k]
            A[i, j] = s


@jit
def _manip(J, A, L):
    """sqrt(det(J J^T)) (0 when rank deficient)."""
    _jjt(J, A)
    if not _cholesky(A, L):
        return 0.0
    w = 1.0
    for i in range(6):
        w *= L[i, i]
    return w


@jit
def ik_solve(q, position, qt, lo, hi, chain, tp2, to2, max_iterations, error_damping,
             lambda_min, lambda_max, w_threshold, max_step):
    """Damped-least-squares iterations on ``q`` (modified in place) towards the site pose
    (``position``, unit quaternion ``qt``), joints clipped to ``[lo, hi]``.

    Returns ``(iterations, |e_p|^2, |e_o|^2, lambda, manipulability)``; the manipulability is
    the one at the seed in ``"manipulability"`` damping mode and at the result otherwise.
    """
    zw = np.empty((6, 3))
    pw = np.empty((6, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, 6))
    A = np.empty((6, 6))
    L = np.empty((6, 6))
    e = np.empty(6)
    y = np.empty(6)
    dq = np.empty(6)
    lam = lambda_min
    it = 0
    w_seed = -1.0
    ep2 = 0.0
    eo2 = 0.0
    if not math.isfinite(position[0] + position[1] + position[2] + qt[0] + qt[1] + qt[2]
                         + qt[3]):
        # a non-finite target is a failed solve: q stays at the seed, errors are infinite
        return 0, math.inf, math.inf, lam, 0.0
    while True:
        _fk(q, chain, zw, pw, R, p)
        e[0] = position[0] - p[0]
        e[1] = position[1] - p[1]
        e[2] = position[2] - p[2]
        qc = mat_to_quat(R)
        # q_err = q_t * conj(q_c), shortest way round
        w = qt[0] * qc[0] + qt[1] * qc[1] + qt[2] * qc[2] + qt[3] * qc[3]
        x = -qt[0] * qc[1] + qt[1] * qc[0] - qt[2] * qc[3] + qt[3] * qc[2]
        yy = -qt[0] * qc[2] + qt[1] * qc[3] + qt[2] * qc[0] - qt[3] * qc[1]
        z = -qt[0] * qc[3] - qt[1] * qc[2] + qt[2] * qc[1] + qt[3] * qc[0]
        if w < 0.0:
            w, x, yy, z = -w, -x, -yy, -z
        s = math.sqrt(x * x + yy * yy + z * z)
        if s > 0.0:
            g = 2.0 * math.atan2(s, w) / s
            e[3], e[4], e[5] = x * g, yy * g, z * g
        else:
            e[3], e[4], e[5] = 0.0, 0.0, 0.0
        ep2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
        eo2 = e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
        if (ep2 <= tp2 and eo2 <= to2) or it >= max_iterations:
            break
        _jacobian(zw, pw, p, J)
        if error_damping:
            lam2 = 0.5 * (ep2 + eo2) + lambda_min * lambda_min
            lam = math.sqrt(lam2)
        else:
            if w_seed < 0.0:
                w_seed = _manip(J, A, L)
            if w_seed < w_threshold:
                lam = max(lambda_min, lambda_max * (1.0 - w_seed / w_threshold))
            else:
                lam = lambda_min
            lam2 = lam * lam
        _jjt(J, A)
        for i in range(6):
            A[i, i] += lam2
        if _cholesky(A, L):
            _chol_solve(L, e, y)
        else:                       # lam = 0 at an exact singularity: least squares
            y[:] = lstsq(A, e, 6.0 * _EPS)          # numpy's default cutoff
        big = 0.0
        for j in range(6):
            acc = 0.0
            for i in range(6):
                acc += J[i, j] * y[i]
            dq[j] = acc
            if abs(acc) > big:
                big = abs(acc)
        scale = max_step / big if big > max_step else 1.0
        for j in range(6):
            v = q[j] + dq[j] * scale
            q[j] = min(max(v, lo[j]), hi[j])
        it += 1
    if w_seed < 0.0:
        _jacobian(zw, pw, p, J)
        w_seed = _manip(J, A, L)
    return it, ep2, eo2, lam, w_seed


@jit
def fk(q, chain):
    """Site position (3,) and rotation matrix (3, 3) at joint angles ``q`` (base frame)."""
    zw = np.empty((6, 3))
    pw = np.empty((6, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    _fk(q, chain, zw, pw, R, p)
    return p, R
