"""The admittance law (thesis eqs. 4.1–4.5) with energy tank, rate limiter and safety limits.

Offsets of the compliant frame ``c`` from the desired frame ``d`` (base frame):

* translation (4.1): ``M_p dv + D_p v + K_p x = f``, ``x = p_c - p_d``, ``v = dx/dt``;
* rotation (4.2–4.3): ``M_o dw + D_o w + K_o* eps_cd = tau`` with ``q_cd = q_c * q_d^-1``,
  ``w = w_c - w_d`` in the base frame, and the passive spring torque ``K_o* eps = 2 E^T K_o eps``
  (``E = eta I - S(eps)``; the thesis prints ``2 E K_o``, which is not a gradient and pumps
  energy for an anisotropic ``K_o``; see ``docs/control.md``);
* the orientation offset is integrated by the exponential map (4.4),
  ``q_cd(t+dt) = exp(dt/2 w) * q_cd(t)``.

Discretisation: implicit midpoint rule with the wrench held over the step (second order,
unconditionally stable for positive parameters, and it dissipates exactly ``dt v_m^T D v_m`` per
step, which the energy tank books); the rotational part uses a discrete gradient of
``V = 2 eps^T K_o eps`` (:func:`rotation_midpoint`).

Energy tank (Ferraguti, Secchi & Fantuzzi): over one step, with the parameters to be used, the
virtual system would exchange with the tank ``E = dt v_m^T D v_m (+ rotation, + singularity
damping) − 1/2 x^T (K_new − K_old) x − 1/2 v^T (M_new − M_old) v (+ rotation)``; the level is
``T += E`` (filling capped at ``t_max``, a share ``fill_fraction`` of dissipation stored). If the
step would empty the tank (below ``t_min``) it is taken with *passive* parameters instead
(damping projected to ``>= passive_damping``, mass and stiffness kept), and until the level is
back above ``t_enable`` only steps that take no energy are accepted. So ``H + T`` only grows by
the external wrench's work: passive for any parameter schedule.

Rate limiter: parameters move towards the requested ones at bounded rates (element by element
for diagonal matrices, otherwise one factor for the whole change so that definiteness is kept).

Parameters and state are the arrays :data:`PARAMS` / :data:`STATE`; the requested parameters
live in the parameter array (``req_*``), the used ones in the state (``used_*``).
"""

from __future__ import annotations

import math

import numpy as np

from .entry import ADM_STEP, centry, vec
from .jit import jit
from .layout import Layout
from .limits import (
    ACTIVE,
    LIMITS,
    clamp_norm,
    limit_rotation,
    limit_translation,
    reach_force,
    singular_gain,
)
from .quat import quat_conj, quat_exp, quat_mul, quat_normalize, quat_to_rotvec
from .small import dot, fill, lstsq, put, quad, sym_eig

__all__ = ["FAULTS", "PARAM_NAMES", "PARAMS", "STATE", "admittance_energy", "admittance_reset",
           "admittance_step", "midpoint_velocities", "passive_projection"]

PARAM_NAMES = ("mass", "damping", "stiffness", "rot_mass", "rot_damping", "rot_stiffness")

PARAMS = Layout(
    "admittance.params", base=LIMITS,
    dt=1,
    req=(6, 3, 3),                          # requested parameters, PARAM_NAMES order
    has_rate=6, rate=6,                     # per parameter (PARAM_NAMES order): limited?, rate
    has_tank=1, tank_initial=1, tank_min=1, tank_max=1, tank_enable=1, tank_fill=1,
    passive_damping=1, passive_rot_damping=1,
    max_force=1, max_torque=1,              # wrench at or beyond these is a sensor fault
)
"""Parameters: the safety limits, the sample time, the *requested* admittance matrices
(``req[k]``, ``k`` in :data:`PARAM_NAMES` order), the rate limiter, the tank and the wrench fault
thresholds."""

STATE = Layout(
    "admittance.state",
    t=1, n_steps=1, fault=1, last_fault=1, n_faults=1, active=1,
    dp=3, dv=3, q_cd=4, dw=3,               # offsets of the compliant from the desired frame
    p_c=3, q_c=4, v_c=3, w_c=3, has_pc=1, has_qc=1,     # the last command and its rates
    p_d_prev=3, q_d_prev=4, has_d_prev=1,
    used=(6, 3, 3),                         # parameters integrated in the last step
    pending=6,                              # requested != used (PARAM_NAMES order)
    tank_level=1, tank_passive=1, tank_n_fallback=1,
)
"""State: the offset dynamics, the last command, the parameters actually integrated in the
last step (after the rate limiter and the tank), the tank."""

FAULTS = {1: "non-finite wrench", 2: "wrench out of range", 3: "non-finite desired position",
          4: "invalid desired quaternion", 5: "non-finite admittance state (numerical fault)",
          6: "non-finite command (numerical fault)"}
"""Fault codes of :func:`admittance_step` (its return value and ``STATE.fault``); the step then
holds the last safe command. Code 7 (:data:`NOTHING_TO_HOLD`): a fault before any valid command
(the caller raises)."""
NOTHING_TO_HOLD = 7

_P = PARAMS.ix
_S = STATE.ix
_EPS = float(np.finfo(float).eps)
_SPEED_BITS = ACTIVE["speed"] | ACTIVE["acceleration"]


# ---------------------------------------------------------------------- the implicit midpoint
# Written in scalars: these run every cycle (the rotation's Newton loop up to 8 times), and in
# compiled code every temporary array is a heap allocation (~50 ns each), which made the
# array-style version of the same arithmetic five times slower.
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
        s = lstsq(A, r, 3.0 * _EPS)                # numpy's default cutoff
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


@jit
def midpoint_velocities_arrays(M, D, K, Mo, Do, Ko, f, tau, sdt, sdr, dp, dv, qcd, dw, h):
    """:func:`midpoint_velocities` with vector arguments and results: ``(v_m (3,), w_m (3,))``."""
    r = midpoint_velocities(M, D, K, Mo, Do, Ko, f[0], f[1], f[2], tau[0], tau[1], tau[2], sdt,
                            sdr, dp, dv, qcd, dw, h)
    v = np.empty(3)
    w = np.empty(3)
    v[0], v[1], v[2], w[0], w[1], w[2] = r
    return v, w


# ---------------------------------------------------------------------- tank and rate limits
@jit
def _is_diagonal(M):
    return (M[0, 1] == 0.0 and M[0, 2] == 0.0 and M[1, 2] == 0.0 and M[1, 0] == 0.0
            and M[2, 0] == 0.0 and M[2, 1] == 0.0)


@jit
def passive_projection(D, floor):
    """Symmetric matrix with eigenvalues raised to at least ``floor`` (same eigenvectors)."""
    out = D.copy()
    if _is_diagonal(D):
        for i in range(3):
            out[i, i] = max(D[i, i], floor)
        return out
    w = np.empty(3)
    V = np.empty((3, 3))
    sym_eig(D, w, V)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += V[i, k] * max(w[k], floor) * V[j, k]
            out[i, j] = acc
    return out


@jit
def rate_limited(cur, req, step):
    """One step of at most ``step`` per element from ``cur`` towards ``req`` (element-wise for
    diagonal matrices, else one factor for the whole change: a point on the segment between two
    definite matrices is definite)."""
    big = 0.0
    for i in range(3):
        for j in range(3):
            big = max(big, abs(req[i, j] - cur[i, j]))
    out = req.copy()
    if big <= step:
        return out
    diag = _is_diagonal(cur) and _is_diagonal(req)
    for i in range(3):
        for j in range(3):
            d = req[i, j] - cur[i, j]
            out[i, j] = cur[i, j] + (min(max(d, -step), step) if diag else d * (step / big))
    return out


@jit
def _quad_change(new, old, x):
    """``x^T (new − old) x``."""
    return quad(new, x) - quad(old, x)


@jit
def _exchange(p, s, par, vm, wm, sd, h):
    """Energy the step with parameters ``par`` (6, 3, 3) gives to the tank (> 0) or takes from
    it (< 0) [J], from the current offsets and used parameters."""
    used = s[_S.used].reshape((6, 3, 3))
    e = quad(par[1], vm) + quad(par[4], wm)
    if sd > 0.0:
        e += sd * (p[_P.singular_damping] * dot(vm, vm) + p[_P.singular_rot_damping]
                   * dot(wm, wm))
    e *= h
    e -= 0.5 * _quad_change(par[0], used[0], s[_S.dv])
    e -= 0.5 * _quad_change(par[2], used[2], s[_S.dp])
    e -= 0.5 * _quad_change(par[3], used[3], s[_S.dw])
    e -= 2.0 * _quad_change(par[5], used[5], s[_S.q_cd][1:])
    return e


@jit
def _tank_can_pay(p, s, e):
    if s[_S.tank_passive] != 0.0:
        return e >= 0.0
    return s[_S.tank_level] + e >= p[_P.tank_min]


@jit
def _tank_update(p, s, e, fallback):
    if e > 0.0:
        e *= p[_P.tank_fill]
    s[_S.tank_level] = min(p[_P.tank_max], s[_S.tank_level] + e)
    if fallback:
        s[_S.tank_n_fallback] += 1.0
        s[_S.tank_passive] = 1.0
    if s[_S.tank_passive] != 0.0 and s[_S.tank_level] >= p[_P.tank_enable]:
        s[_S.tank_passive] = 0.0


# ---------------------------------------------------------------------- lifecycle
@jit
def admittance_reset(p, s, p_c, q_c, p_d, q_d, has_pose, has_desired):
    """Zero the offsets and refill the tank; used parameters = requested ones. With
    ``has_pose`` the compliant pose starts at ``(p_c, q_c)`` (unit quaternion) and, with
    ``has_desired``, the offsets are taken from the desired pose ``(p_d, q_d)``."""
    fill(s, 0.0)
    qcd = s[_S.q_cd]
    qcd[0] = 1.0
    if has_pose:
        put(s[_S.p_c], p_c)
        put(s[_S.q_c], q_c)
        s[_S.has_pc] = 1.0
        s[_S.has_qc] = 1.0
        if has_desired:
            dp = s[_S.dp]
            for i in range(3):
                dp[i] = p_c[i] - p_d[i]
            put(qcd, quat_mul(q_c, quat_conj(q_d)))
    put(s[_S.used], p[_P.req])
    s[_S.tank_level] = p[_P.tank_initial]


@jit
def admittance_energy(p, s):
    """Energy stored in the offset dynamics with the used parameters [J]."""
    used = s[_S.used].reshape((6, 3, 3))
    return (0.5 * quad(used[0], s[_S.dv]) + 0.5 * quad(used[2], s[_S.dp])
            + 0.5 * quad(used[3], s[_S.dw]) + 2.0 * quad(used[5], s[_S.q_cd][1:]))


@jit
def request_parameter(p, s, k, value):
    """Request parameter ``k`` (:data:`PARAM_NAMES` order) = ``value`` (3, 3), validated by the
    caller; it applies from the next step (through the rate limiter and the tank)."""
    req = p[_P.req].reshape((6, 3, 3))
    req[k] = value
    s[_S.pending][k] = 1.0


# ---------------------------------------------------------------------- one step
@jit
def _hold(p, s, code, p_d, q_d, pd_ok, qd_ok, p_out, q_out):
    """Fault: keep the last safe command, zero the offset velocities, record ``code``."""
    s[_S.fault] = code
    s[_S.last_fault] = code
    s[_S.n_faults] += 1.0
    pc, qc = s[_S.p_c], s[_S.q_c]
    valid = s[_S.has_pc] != 0.0 and s[_S.has_qc] != 0.0 and math.isfinite(pc.sum() + qc.sum())
    if not valid:
        if not (pd_ok and qd_ok):
            s[_S.fault] = NOTHING_TO_HOLD
            return NOTHING_TO_HOLD
        put(pc, p_d)
        put(qc, q_d)
        s[_S.has_pc] = 1.0
        s[_S.has_qc] = 1.0
    fill(s[_S.dv], 0.0)
    fill(s[_S.dw], 0.0)
    fill(s[_S.v_c], 0.0)
    fill(s[_S.w_c], 0.0)
    dp, qcd = s[_S.dp], s[_S.q_cd]
    if pd_ok:
        for i in range(3):
            dp[i] = pc[i] - p_d[i]
    if qd_ok:
        put(qcd, quat_mul(qc, quat_conj(q_d)))
    if not math.isfinite(dp.sum() + qcd.sum()):     # corrupted offsets
        fill(dp, 0.0)
        fill(qcd, 0.0)
        qcd[0] = 1.0
    s[_S.t] += p[_P.dt]
    put(p_out, pc)
    put(q_out, qc)
    return code


@jit
def _check_input(p, force, torque, p_d, q_d):
    """Input fault code (0 = fine), whether ``p_d`` / ``q_d`` are usable, and ``q_d``
    normalised."""
    fm, tm = p[_P.max_force], p[_P.max_torque]
    in_range = True
    for i in range(3):      # NaN fails every comparison, inf fails the range
        if not (-fm < force[i] < fm and -tm < torque[i] < tm):
            in_range = False
    code = 0
    if not in_range:
        code = 2 if math.isfinite(force.sum() + torque.sum()) else 1
    pd_ok = math.isfinite(p_d.sum())
    n2 = dot(q_d, q_d)
    qd_ok = 0.25 < n2 < 2.25
    qd = q_d.copy()
    if qd_ok:
        g = 1.0 / math.sqrt(n2)
        for i in range(4):
            qd[i] *= g
    if code == 0 and not pd_ok:
        code = 3
    if code == 0 and not qd_ok:
        code = 4
    return code, pd_ok, qd_ok, qd


@jit
def _parameters(p, s, h, par):
    """The parameters of this step into ``par`` (6, 3, 3): the used ones, and for pending
    requests the requested ones through the rate limiter."""
    used = s[_S.used].reshape((6, 3, 3))
    req = p[_P.req].reshape((6, 3, 3))
    pending, has_rate, rate = s[_S.pending], p[_P.has_rate], p[_P.rate]
    for k in range(6):
        if pending[k] == 0.0:
            par[k] = used[k]
        elif has_rate[k] != 0.0:
            par[k] = rate_limited(used[k], req[k], rate[k] * h)
        else:
            par[k] = req[k]


@jit
def _fallback_parameters(p, s, par):
    """Passive parameters (the tank cannot pay): the used ones, damping projected to at least
    the passive damping (from the requested damping when one is pending)."""
    used = s[_S.used].reshape((6, 3, 3))
    req = p[_P.req].reshape((6, 3, 3))
    pending = s[_S.pending]
    for k in range(6):
        par[k] = used[k]
    par[1] = passive_projection(req[1] if pending[1] != 0.0 else used[1],
                                p[_P.passive_damping])
    par[4] = passive_projection(req[4] if pending[4] != 0.0 else used[4],
                                p[_P.passive_rot_damping])


@jit
def _keep_parameters(p, s, par, fallback):
    """``par`` becomes the used parameters; which requests are still pending."""
    used = s[_S.used].reshape((6, 3, 3))
    req = p[_P.req].reshape((6, 3, 3))
    pending = s[_S.pending]
    for k in range(6):
        if pending[k] == 0.0 and not fallback:
            continue                            # unchanged: used = requested already
        same = True
        for i in range(3):
            for j in range(3):
                used[k, i, j] = par[k, i, j]
                if req[k, i, j] != par[k, i, j]:
                    same = False
        pending[k] = 0.0 if same else 1.0


@jit
def admittance_step(p, s, force, torque, p_d, q_d, manipulability, p_out, q_out):
    """Advance one ``dt`` with wrench ``force`` (3,) [N], ``torque`` (3,) [N·m] (base frame,
    acting on the compliant frame) and desired pose ``p_d`` (3,), ``q_d`` (4,); the compliant
    pose goes to ``p_out`` (3,), ``q_out`` (4,). ``manipulability`` feeds the singularity
    damping (``inf``: none). Returns 0, or a fault code (:data:`FAULTS`; the step then holds)."""
    h = p[_P.dt]
    code, pd_ok, qd_ok, qd = _check_input(p, force, torque, p_d, q_d)
    if code != 0:
        return _hold(p, s, code, p_d, qd, pd_ok, qd_ok, p_out, q_out)
    s[_S.fault] = 0.0
    pc_prev, qc_prev = s[_S.p_c], s[_S.q_c]
    dp, dv, qcd, dw = s[_S.dp], s[_S.dv], s[_S.q_cd], s[_S.dw]
    if s[_S.has_pc] == 0.0:
        for i in range(3):
            pc_prev[i] = p_d[i] + dp[i]
        s[_S.has_pc] = 1.0
    if s[_S.has_qc] == 0.0:
        put(qc_prev, quat_mul(qcd, qd))
        s[_S.has_qc] = 1.0

    # -- parameters: requested -> rate limited (pending ones only) -> tank
    par = np.empty((6, 3, 3))
    _parameters(p, s, h, par)
    fr = np.zeros(3)
    active = reach_force(p, pc_prev, fr)
    for i in range(3):
        fr[i] += force[i]                       # the wrench plus the reach springs
    sd, sbit = singular_gain(p, manipulability)
    active |= sbit
    sdt, sdr = sd * p[_P.singular_damping], sd * p[_P.singular_rot_damping]
    vm, wm = midpoint_velocities_arrays(par[0], par[1], par[2], par[3], par[4], par[5], fr,
                                        torque, sdt, sdr, dp, dv, qcd, dw, h)
    if not math.isfinite(vm.sum() + wm.sum()):
        return _hold(p, s, np.int64(5), p_d, qd, np.bool_(True), np.bool_(True), p_out, q_out)
    fallback = False
    tank_level, tank_passive = s[_S.tank_level], s[_S.tank_passive]
    tank_n = s[_S.tank_n_fallback]
    if p[_P.has_tank] != 0.0:
        e = _exchange(p, s, par, vm, wm, sd, h)
        if not _tank_can_pay(p, s, e):
            fallback = True
            _fallback_parameters(p, s, par)
            vm, wm = midpoint_velocities_arrays(par[0], par[1], par[2], par[3], par[4],
                                                par[5], fr, torque, sdt, sdr, dp, dv, qcd,
                                                dw, h)
            e = _exchange(p, s, par, vm, wm, sd, h)
        _tank_update(p, s, e, fallback)

    # -- integrate (implicit midpoint; exponential map for the orientation offset)
    dp_new = np.empty(3)
    dv_new = np.empty(3)
    dw_new = np.empty(3)
    p_c = np.empty(3)
    for i in range(3):
        dp_new[i] = dp[i] + h * vm[i]
        dv_new[i] = 2.0 * vm[i] - dv[i]
        dw_new[i] = 2.0 * wm[i] - dw[i]
        p_c[i] = p_d[i] + dp_new[i]
    q_new = quat_normalize(quat_mul(quat_exp(wm, h), qcd))
    q_c = quat_mul(q_new, qd)
    if dot(q_c, qc_prev) < 0.0:
        for i in range(4):
            q_c[i] = -q_c[i]                    # keep the output hemisphere continuous
    v_c = np.empty(3)
    w_c = np.empty(3)
    bits_t = limit_translation(p, p_c, pc_prev, s[_S.v_c], h, v_c)
    bits_r = limit_rotation(p, q_c, qc_prev, s[_S.w_c], h, w_c)
    active |= bits_t | bits_r
    has_prev = s[_S.has_d_prev] != 0.0
    if bits_t:          # keep the offset state consistent with what was commanded
        v_d = np.zeros(3)
        if has_prev:
            pdp = s[_S.p_d_prev]
            for i in range(3):
                v_d[i] = (p_d[i] - pdp[i]) / h
            if p[_P.has_speed] != 0.0:
                clamp_norm(v_d, p[_P.max_speed])
        for i in range(3):
            dp_new[i] = p_c[i] - p_d[i]
            dv_new[i] = v_c[i] - v_d[i]
    if bits_r:
        w_d = np.zeros(3)
        if has_prev:
            w_d = quat_to_rotvec(quat_mul(qd, quat_conj(s[_S.q_d_prev])))
            for i in range(3):
                w_d[i] /= h
            if p[_P.has_angular_speed] != 0.0:
                clamp_norm(w_d, p[_P.max_angular_speed])
        q_new = quat_mul(q_c, quat_conj(qd))
        for i in range(3):
            dw_new[i] = w_c[i] - w_d[i]
    if not math.isfinite(p_c.sum() + q_c.sum() + dv_new.sum() + dw_new.sum() + q_new.sum()
                         + v_c.sum() + w_c.sum()):
        s[_S.tank_level], s[_S.tank_passive] = tank_level, tank_passive
        s[_S.tank_n_fallback] = tank_n
        return _hold(p, s, np.int64(6), p_d, qd, np.bool_(True), np.bool_(True), p_out, q_out)
    _keep_parameters(p, s, par, fallback)
    put(dp, dp_new)
    put(dv, dv_new)
    put(qcd, q_new)
    put(dw, dw_new)
    put(pc_prev, p_c)
    put(qc_prev, q_c)
    put(s[_S.v_c], v_c)
    put(s[_S.w_c], w_c)
    put(s[_S.p_d_prev], p_d)
    put(s[_S.q_d_prev], qd)
    s[_S.has_d_prev] = 1.0
    s[_S.active] = active
    s[_S.t] += h
    s[_S.n_steps] += 1.0
    put(p_out, p_c)
    put(q_out, q_c)
    return 0


_ENTRY = []


def entry_point():
    """The C entry point of :func:`admittance_step` (:data:`cocarry.core.entry.ADM_STEP`),
    compiled or loaded from the disk cache on first use: what the cycle and
    :class:`cocarry.control.AdmittanceController` call."""
    if not _ENTRY:
        @centry(ADM_STEP)
        def c_step(p, n_p, s, n_s, force, torque, p_d, q_d, manipulability, p_out, q_out):
            return admittance_step(vec(p, n_p), vec(s, n_s), vec(force, 3), vec(torque, 3),
                                   vec(p_d, 3), vec(q_d, 4), manipulability, vec(p_out, 3),
                                   vec(q_out, 4))
        _ENTRY.append(c_step)
    return _ENTRY[0]
