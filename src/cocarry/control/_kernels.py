"""Compiled (numba) arithmetic of one admittance step: the implicit-midpoint velocities.

Why hand-written and compiled: this is the same arithmetic as the plain-float Python it
replaced (operation for operation, so results agree to the last bits), but a Python function
call per 3x3 product costs more than the product; one compiled call replaces ~40 Python calls
per 2 ms cycle. The rotational equations are documented on :func:`rotation_midpoint`.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.jit import jit

__all__ = ["midpoint_velocities", "rotation_midpoint"]

_EPS = float(np.finfo(float).eps)   # a compile-time constant in the kernels


@jit
def _solve3(a, b_, c, d, e, f, g, h, i, x, y, z):
    """3x3 solve by Cramer's rule (LAPACK's call overhead is ~10x the arithmetic); least
    squares when (nearly) singular."""
    c0 = e * i - f * h
    c1 = f * g - d * i
    c2 = d * h - e * g
    det = a * c0 + b_ * c1 + c * c2
    scale = abs(a) + abs(e) + abs(i)
    if abs(det) <= 1e-12 * scale * scale * scale:
        A = np.array([[a, b_, c], [d, e, f], [g, h, i]])
        r = np.array([x, y, z])
        s = np.linalg.lstsq(A, r, rcond=3.0 * _EPS)[0]   # numpy's default cutoff
        return s[0], s[1], s[2]
    inv = 1.0 / det
    return ((c0 * x + (c * h - b_ * i) * y + (b_ * f - c * e) * z) * inv,
            (c1 * x + (a * i - c * g) * y + (c * d - a * f) * z) * inv,
            (c2 * x + (b_ * g - a * h) * y + (a * e - b_ * d) * z) * inv)


@jit
def _quad(K, x0, x1, x2):
    return (x0 * (K[0, 0] * x0 + K[0, 1] * x1 + K[0, 2] * x2)
            + x1 * (K[1, 0] * x0 + K[1, 1] * x1 + K[1, 2] * x2)
            + x2 * (K[2, 0] * x0 + K[2, 1] * x1 + K[2, 2] * x2))


@jit
def _discrete_gradient(Ko, eta, ex, ey, ez, v0, w0, w1, w2, h):
    """Elastic torque over a step with midpoint velocity w (see :func:`rotation_midpoint`)."""
    dx, dy, dz = h * w0, h * w1, h * w2
    n2 = dx * dx + dy * dy + dz * dz
    n = 0.25 * math.sqrt(n2)
    sn = 0.25 * (math.sin(n) / n if n > 1e-12 else 1.0)
    c = math.cos(n)
    ux, uy, uz = dx * sn, dy * sn, dz * sn
    mw = c * eta - ux * ex - uy * ey - uz * ez
    mx = c * ex + eta * ux + uy * ez - uz * ey
    my = c * ey + eta * uy + uz * ex - ux * ez
    mz = c * ez + eta * uz + ux * ey - uy * ex
    kx = Ko[0, 0] * mx + Ko[0, 1] * my + Ko[0, 2] * mz
    ky = Ko[1, 0] * mx + Ko[1, 1] * my + Ko[1, 2] * mz
    kz = Ko[2, 0] * mx + Ko[2, 1] * my + Ko[2, 2] * mz
    gx = 2.0 * (mw * kx + my * kz - mz * ky)
    gy = 2.0 * (mw * ky + mz * kx - mx * kz)
    gz = 2.0 * (mw * kz + mx * ky - my * kx)
    if n2 <= 1e-16:
        return gx, gy, gz
    fx = c * mx + mw * ux + uy * mz - uz * my
    fy = c * my + mw * uy + uz * mx - ux * mz
    fz = c * mz + mw * uz + ux * my - uy * mx
    cc = (2.0 * _quad(Ko, fx, fy, fz) - v0 - (gx * dx + gy * dy + gz * dz)) / n2
    return gx + cc * dx, gy + cc * dy, gz + cc * dz


@jit
def rotation_midpoint(Mo, Do, Ko, t0, t1, t2, sdr, qcd, dw, h):
    """Midpoint angular velocity of one rotational step (floats ``w_m``).

    Solves ``(2 M_o / h + D_o) w_m + tau_el(w_m) = tau + 2 M_o w_0 / h`` (implicit midpoint,
    ``w_1 = 2 w_m - w_0``, ``q_1 = exp(h/2 w_m) * q_0``) where ``tau_el`` is a *discrete
    gradient* of ``V = 2 eps^T K_o eps``: the midpoint-pose torque ``2 E^T K_o eps`` plus the
    correction along ``delta = h w_m`` that makes ``tau_el . delta = V(q_1) - V(q_0)``
    exactly. Then ``H_1 - H_0 = h w_m . (tau - D_o w_m)`` to round-off: undamped motion
    conserves energy and the tank's dissipation term is exact. Newton iterations with the
    linearised Jacobian ``2 M_o / h + D_o + h/2 E^T K_o E`` (typically one correction after
    the linearised first iterate at 2 ms).
    """
    c2, hh = 2.0 / h, 0.5 * h
    eta, e0, e1, e2 = qcd[0], qcd[1], qcd[2], qcd[3]
    w0, w1, w2 = dw[0], dw[1], dw[2]
    m00, m01, m02 = Mo[0, 0], Mo[0, 1], Mo[0, 2]
    m10, m11, m12 = Mo[1, 0], Mo[1, 1], Mo[1, 2]
    m20, m21, m22 = Mo[2, 0], Mo[2, 1], Mo[2, 2]
    b00, b01, b02 = c2 * m00 + Do[0, 0] + sdr, c2 * m01 + Do[0, 1], c2 * m02 + Do[0, 2]
    b10, b11, b12 = c2 * m10 + Do[1, 0], c2 * m11 + Do[1, 1] + sdr, c2 * m12 + Do[1, 2]
    b20, b21, b22 = c2 * m20 + Do[2, 0], c2 * m21 + Do[2, 1], c2 * m22 + Do[2, 2] + sdr
    r0 = t0 + c2 * (m00 * w0 + m01 * w1 + m02 * w2)
    r1 = t1 + c2 * (m10 * w0 + m11 * w1 + m12 * w2)
    r2 = t2 + c2 * (m20 * w0 + m21 * w1 + m22 * w2)
    k00, k01, k02 = Ko[0, 0], Ko[0, 1], Ko[0, 2]
    k10, k11, k12 = Ko[1, 0], Ko[1, 1], Ko[1, 2]
    k20, k21, k22 = Ko[2, 0], Ko[2, 1], Ko[2, 2]
    if not (k00 != 0.0 or k01 != 0.0 or k02 != 0.0 or k11 != 0.0 or k12 != 0.0
            or k22 != 0.0):
        return _solve3(b00, b01, b02, b10, b11, b12, b20, b21, b22, r0, r1, r2)
    p00 = eta * k00 - e2 * k10 + e1 * k20
    p01 = eta * k01 - e2 * k11 + e1 * k21
    p02 = eta * k02 - e2 * k12 + e1 * k22
    p10 = e2 * k00 + eta * k10 - e0 * k20
    p11 = e2 * k01 + eta * k11 - e0 * k21
    p12 = e2 * k02 + eta * k12 - e0 * k22
    p20 = -e1 * k00 + e0 * k10 + eta * k20
    p21 = -e1 * k01 + e0 * k11 + eta * k21
    p22 = -e1 * k02 + e0 * k12 + eta * k22
    a00 = b00 + hh * (p00 * eta - p01 * e2 + p02 * e1)
    a01 = b01 + hh * (p00 * e2 + p01 * eta - p02 * e0)
    a02 = b02 + hh * (-p00 * e1 + p01 * e0 + p02 * eta)
    a10 = b10 + hh * (p10 * eta - p11 * e2 + p12 * e1)
    a11 = b11 + hh * (p10 * e2 + p11 * eta - p12 * e0)
    a12 = b12 + hh * (-p10 * e1 + p11 * e0 + p12 * eta)
    a20 = b20 + hh * (p20 * eta - p21 * e2 + p22 * e1)
    a21 = b21 + hh * (p20 * e2 + p21 * eta - p22 * e0)
    a22 = b22 + hh * (-p20 * e1 + p21 * e0 + p22 * eta)
    x0, x1, x2 = _solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22,
                         r0 - 2.0 * (p00 * e0 + p01 * e1 + p02 * e2),
                         r1 - 2.0 * (p10 * e0 + p11 * e1 + p12 * e2),
                         r2 - 2.0 * (p20 * e0 + p21 * e1 + p22 * e2))
    v0 = 2.0 * _quad(Ko, e0, e1, e2)
    for _ in range(8):
        g0, g1, g2 = _discrete_gradient(Ko, eta, e0, e1, e2, v0, x0, x1, x2, h)
        dx0, dx1, dx2 = _solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22,
                                b00 * x0 + b01 * x1 + b02 * x2 + g0 - r0,
                                b10 * x0 + b11 * x1 + b12 * x2 + g1 - r1,
                                b20 * x0 + b21 * x1 + b22 * x2 + g2 - r2)
        y0, y1, y2 = x0 - dx0, x1 - dx1, x2 - dx2
        done = abs(dx0) + abs(dx1) + abs(dx2) <= 1e-10 * (1.0 + abs(x0) + abs(x1) + abs(x2))
        x0, x1, x2 = y0, y1, y2
        if done:
            break
    return x0, x1, x2


@jit
def midpoint_velocities(M, D, K, Mo, Do, Ko, f0, f1, f2, t0, t1, t2, sdt, sdr, dp, dv, qcd,
                        dw, h):
    """Midpoint velocities ``(v_m (3), w_m (3))`` of one implicit-midpoint admittance step.

    Translation: ``(2M/h + D + h/2 K + sdt I) v_m = f - K dp + 2M/h dv``; rotation:
    :func:`rotation_midpoint`. Diagonal translational matrices take the per-axis division (as
    the Python path did), others Cramer's rule.
    """
    c2, hh = 2.0 / h, 0.5 * h
    diag = True
    for r in range(3):
        for c in range(3):
            if r != c and (M[r, c] != 0.0 or D[r, c] != 0.0 or K[r, c] != 0.0):
                diag = False
    a0 = c2 * M[0, 0] + D[0, 0] + hh * K[0, 0] + sdt
    a1 = c2 * M[1, 1] + D[1, 1] + hh * K[1, 1] + sdt
    a2 = c2 * M[2, 2] + D[2, 2] + hh * K[2, 2] + sdt
    if diag and a0 != 0.0 and a1 != 0.0 and a2 != 0.0:
        v0 = (f0 - K[0, 0] * dp[0] + c2 * M[0, 0] * dv[0]) / a0
        v1 = (f1 - K[1, 1] * dp[1] + c2 * M[1, 1] * dv[1]) / a1
        v2 = (f2 - K[2, 2] * dp[2] + c2 * M[2, 2] * dv[2]) / a2
    else:
        fv = np.array([f0, f1, f2])
        r = np.empty(3)
        A = np.empty((3, 3))
        for i in range(3):
            r[i] = fv[i] - (K[i, 0] * dp[0] + K[i, 1] * dp[1] + K[i, 2] * dp[2]) \
                + c2 * (M[i, 0] * dv[0] + M[i, 1] * dv[1] + M[i, 2] * dv[2])
            for j in range(3):
                A[i, j] = c2 * M[i, j] + D[i, j] + hh * K[i, j] + (sdt if i == j else 0.0)
        v0, v1, v2 = _solve3(A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0],
                             A[2, 1], A[2, 2], r[0], r[1], r[2])
    w0, w1, w2 = rotation_midpoint(Mo, Do, Ko, t0, t1, t2, sdr, qcd, dw, h)
    return v0, v1, v2, w0, w1, w2


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, not in the first timed cycle."""
    e, z = np.eye(3), np.zeros(3)
    midpoint_velocities(e, e, e, e, e, e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, z, z,
                        np.array([1.0, 0.0, 0.0, 0.0]), z, 0.002)
