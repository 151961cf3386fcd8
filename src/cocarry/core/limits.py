"""Safety limits of the commanded compliant pose (thesis §7.1), compiled.

The fields (:data:`LIMITS`) are the first part of the admittance's parameter array
(:data:`cocarry.core.admittance.PARAMS` extends this layout), so these functions take that
array. A limit is off when its flag ``has_*`` is 0. What acted in a cycle is a bit mask
(:data:`ACTIVE`) in the admittance state.

* TCP linear / angular **speed** and **acceleration** limits on the command;
* a **workspace box** (base frame) the commanded position never leaves;
* **reachability stiffening**: a radial virtual spring around the shoulder whose stiffness rises
  exponentially from ``reach_k_min`` at ``reach_start`` to ``reach_k_max`` at ``reach_max``
  (hard radial clamp at ``reach_max``), a gradient of a potential (adds no energy);
* the same stiffening **inside a cylinder around the base z axis** (``inner_start`` ->
  ``inner_min``, the shoulder singularity), hard clamp at ``inner_min``;
* **singularity damping**: extra admittance damping rising quadratically as the manipulability
  ``w`` drops below ``w_threshold``.
"""

from __future__ import annotations

import math

from .jit import jit
from .layout import Layout
from .quat import quat_conj, quat_exp, quat_mul, quat_to_rotvec
from .small import fill, put

__all__ = ["ACTIVE", "LIMITS", "limit_rotation", "limit_translation", "reach_force",
           "singular_gain"]

ACTIVE = {"speed": 1, "acceleration": 2, "angular_speed": 4, "angular_acceleration": 8,
          "workspace": 16, "reach": 32, "reach_inner": 64, "reach_clamp": 128,
          "reach_inner_clamp": 256, "singularity": 512, "speed_governor": 1024}
"""Bits of the ``active`` mask: which limit acted in the last cycle."""

LIMITS = Layout(
    "limits",
    has_speed=1, max_speed=1, has_angular_speed=1, max_angular_speed=1,
    has_acc=1, max_acc=1, has_angular_acc=1, max_angular_acc=1,
    has_workspace=1, workspace_min=3, workspace_max=3,
    reach_center=3, has_reach=1, reach_start=1, reach_max=1, reach_k_min=1, reach_k_max=1,
    reach_exponent=1, has_inner=1, inner_start=1, inner_min=1,
    has_singular=1, w_threshold=1, singular_damping=1, singular_rot_damping=1,
)

_L = LIMITS.ix
_SPEED, _ACC = ACTIVE["speed"], ACTIVE["acceleration"]
_ASPEED, _AACC = ACTIVE["angular_speed"], ACTIVE["angular_acceleration"]
_WS, _REACH, _INNER = ACTIVE["workspace"], ACTIVE["reach"], ACTIVE["reach_inner"]
_RCLAMP, _ICLAMP, _SING = ACTIVE["reach_clamp"], ACTIVE["reach_inner_clamp"], ACTIVE["singularity"]


@jit
def _profile(p, x):
    """Exponential rise from the minimum (x = 0) to the maximum stiffness (x = 1)."""
    x = min(1.0, x)
    b = p[_L.reach_exponent]
    kmin = p[_L.reach_k_min]
    return kmin + (p[_L.reach_k_max] - kmin) * (math.expm1(b * x) / math.expm1(b))


@jit
def reach_stiffness(p, r):
    """Stiffness [N/m] of the reach spring at distance ``r`` from the reach centre."""
    if p[_L.has_reach] == 0.0 or r <= p[_L.reach_start]:
        return p[_L.reach_k_min]
    return _profile(p, (r - p[_L.reach_start]) / (p[_L.reach_max] - p[_L.reach_start]))


@jit
def inner_stiffness(p, rho):
    """Stiffness [N/m] of the inner-cylinder spring at distance ``rho`` from the base z axis."""
    if p[_L.has_inner] == 0.0 or rho >= p[_L.inner_start]:
        return p[_L.reach_k_min]
    return _profile(p, (p[_L.inner_start] - rho) / (p[_L.inner_start] - p[_L.inner_min]))


@jit
def reach_force(p, pos, f_out):
    """Restoring force [N] at the commanded position ``pos`` (outer sphere and inner cylinder)
    into ``f_out``; returns the active bits (0: no force)."""
    fill(f_out, 0.0)
    bits = 0
    if p[_L.has_reach] != 0.0:
        c = p[_L.reach_center]
        d = pos - c
        r = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if r > p[_L.reach_start]:
            bits |= _REACH
            g = -reach_stiffness(p, r) * (r - p[_L.reach_start]) / r
            f_out += d * g
    if p[_L.has_inner] != 0.0:
        rho = math.sqrt(pos[0] * pos[0] + pos[1] * pos[1])
        if rho < p[_L.inner_start]:
            bits |= _INNER
            g = inner_stiffness(p, rho) * (p[_L.inner_start] - rho) / max(rho, 1e-9)
            f_out[0] += pos[0] * g
            f_out[1] += pos[1] * g
    return bits


@jit
def singular_gain(p, w):
    """Fraction in [0, 1] of the singularity damping at manipulability ``w`` (and its bit)."""
    if p[_L.has_singular] == 0.0 or not w < p[_L.w_threshold]:
        return 0.0, 0
    s = 1.0 - max(w, 0.0) / p[_L.w_threshold]
    return s * s, _SING


@jit
def _clamp_rate(v, v_prev, dt, has_acc, max_acc, has_speed, max_speed, acc_bit, speed_bit):
    """Clamp the change of velocity ``v`` (in place) from ``v_prev`` to ``max_acc dt``, then
    its norm to ``max_speed``; returns the bits of the limits that acted."""
    bits = 0
    if has_acc:
        d = v - v_prev
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        amax = max_acc * dt
        if n > amax:
            put(v, v_prev + d * (amax / n))
            bits |= acc_bit
    if has_speed:
        n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if n > max_speed:
            v *= max_speed / n
            bits |= speed_bit
    return bits


@jit
def limit_translation(p, pos, p_prev, v_prev, dt, v_out):
    """Clamp the commanded position ``pos`` (in place; acceleration, speed, workspace, reach);
    its velocity from ``p_prev`` goes to ``v_out``. Returns the active bits."""
    inv = 1.0 / dt
    v_out[:] = (pos - p_prev) * inv
    bits = _clamp_rate(v_out, v_prev, dt, p[_L.has_acc] != 0.0, p[_L.max_acc],
                       p[_L.has_speed] != 0.0, p[_L.max_speed], _ACC, _SPEED)
    if bits:
        put(pos, p_prev + v_out * dt)
    if p[_L.has_workspace] != 0.0:
        lo, hi = p[_L.workspace_min], p[_L.workspace_max]
        moved = False
        for i in range(3):
            c = min(max(pos[i], lo[i]), hi[i])
            if c != pos[i]:
                pos[i] = c
                moved = True
        if moved:
            bits |= _WS
            v_out[:] = (pos - p_prev) * inv
    if p[_L.has_reach] != 0.0:
        c = p[_L.reach_center]
        d = pos - c
        r = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if r > p[_L.reach_max]:
            bits |= _RCLAMP
            put(pos, c + d * (p[_L.reach_max] / r))
            v_out[:] = (pos - p_prev) * inv
    if p[_L.has_inner] != 0.0:
        rho = math.sqrt(pos[0] * pos[0] + pos[1] * pos[1])
        rmin = p[_L.inner_min]
        if rho < rmin:
            bits |= _ICLAMP
            if rho < 1e-9:
                pos[0], pos[1] = rmin, 0.0
            else:
                pos[0] *= rmin / rho
                pos[1] *= rmin / rho
            v_out[:] = (pos - p_prev) * inv
    return bits


@jit
def limit_rotation(p, q, q_prev, w_prev, dt, w_out):
    """Clamp the angular acceleration and speed of the commanded orientation ``q`` (in place);
    its angular velocity from ``q_prev`` goes to ``w_out``. Returns the active bits."""
    put(w_out, quat_to_rotvec(quat_mul(q, quat_conj(q_prev))) / dt)
    if p[_L.has_angular_speed] == 0.0 and p[_L.has_angular_acc] == 0.0:
        return 0
    bits = _clamp_rate(w_out, w_prev, dt, p[_L.has_angular_acc] != 0.0, p[_L.max_angular_acc],
                       p[_L.has_angular_speed] != 0.0, p[_L.max_angular_speed], _AACC, _ASPEED)
    if bits:
        qn = quat_mul(quat_exp(w_out, dt), q_prev)
        put(q, qn / math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2))
    return bits


@jit
def clamp_norm(v, limit):
    """``v`` scaled (in place) to norm ``limit`` when longer; True when it was."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n > limit:
        v *= limit / n
        return True
    return False



