"""The simulated human: the arm's force law (ground truth) and its coupling to the MuJoCo scene.

Arm (per axis, or with full 3×3 matrices, base frame)::

    f = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ

``f`` is the force the human applies to the carried object, ``x`` the hand/object position and
``x_h`` the intended position, linearly interpolated from samples (:data:`INTENTION`; held
constant outside their span). Parameters may change over time: each row of
``changes`` moves some of ``M_h, D_h, K_h`` to new values from time ``t`` on, linearly over
``ramp`` seconds (``[t, ramp, has_mass, has_damping, has_stiffness, mass (9), damping (9),
stiffness (9)]``, rows sorted by ``t``).

Coupling (:func:`coupling_apply`, once per control period before the physics steps): the hand
body is a point mass ``m_body`` (the mean of ``diag(M_h)``) rigidly attached to the object, so the
``− M_h ẍ`` term comes from the physics itself; the applied force is the rest of the arm law,
``f + m_body a`` (``a``: the hand's finite-difference acceleration), plus the support of the arm's
own weight. :func:`coupling_read` (after the period) reads the force the human applies to the
object from the hand's force sensor: the engine, not a formula, produces it.
"""

from __future__ import annotations

import numpy as np

from .jit import jit
from .layout import Layout, dyn1, dyn2, dynamic
from .mujoco_c import mj_objectVelocity
from .small import mv, put

__all__ = ["ARM_PARAMS", "ARM_STATE", "CHANGE_WIDTH", "COUPLING_PARAMS", "COUPLING_STATE",
           "INTENTION", "arm_force", "arm_forces", "arm_law", "arm_parameters",
           "coupling_apply", "coupling_read", "intention_at", "intention_sample"]

CHANGE_WIDTH = 32
"""Columns of a ``changes`` row."""

ARM_PARAMS = Layout(
    "human.arm.params",
    mass=(3, 3), damping=(3, 3), stiffness=(3, 3),       # base parameters [kg, N·s/m, N/m]
    changes=dynamic(2),                                  # (n_changes, CHANGE_WIDTH)
)
INTENTION = Layout("human.intention", uniform=1, t0=1, h=1, t=dynamic(1), pos=dynamic(2),
                   vel=dynamic(2))
"""The intended hand motion as samples ``t`` (n,), ``pos``, ``vel`` (n, 3); ``uniform`` = 1 when
``t = t0 + k h`` (a cheaper lookup)."""
ARM_STATE = Layout("human.arm.state", mass=(3, 3), damping=(3, 3), stiffness=(3, 3))
"""The parameters in force at the last evaluated time (for the log)."""

COUPLING_PARAMS = Layout("human.coupling.params", hand_body=1, hand_site=1, hand_sadr=1,
                         obj_site=1, gravity=1)
COUPLING_STATE = Layout("human.coupling.state", has_prev=1, t_prev=1, v_prev=3, a=3, last_x=3,
                        muscle=3, m_body=1, interaction=3)

_A = ARM_PARAMS.ix
_I = INTENTION.ix
_AS = ARM_STATE.ix
_CP = COUPLING_PARAMS.ix
_CS = COUPLING_STATE.ix


@jit
def arm_parameters(p, t, s):
    """The parameters in force at time ``t`` into the state ``s`` (:data:`ARM_STATE`)."""
    cur = np.empty((3, 9))
    cur[0] = p[_A.mass]
    cur[1] = p[_A.damping]
    cur[2] = p[_A.stiffness]
    ch = dyn2(p, _A.changes)
    for r in range(ch.shape[0]):
        tc, ramp = ch[r, 0], ch[r, 1]
        if t < tc:
            break
        w = 1.0 if ramp == 0.0 or t >= tc + ramp else (t - tc) / ramp
        for k in range(3):
            if ch[r, 2 + k] != 0.0:
                new = ch[r, 5 + 9 * k:14 + 9 * k]
                if w == 1.0:
                    cur[k] = new
                else:
                    cur[k] = cur[k] + w * (new - cur[k])
    put(s[_AS.mass], cur[0])
    put(s[_AS.damping], cur[1])
    put(s[_AS.stiffness], cur[2])


@jit
def intention_at(ip, t, x_out, v_out):
    """The intended position and velocity at time ``t`` (linear interpolation, held outside
    the samples) from :data:`INTENTION` ``ip``."""
    tt = dyn1(ip, _I.t)
    pos = dyn2(ip, _I.pos)
    vel = dyn2(ip, _I.vel)
    n = pos.shape[0]
    if n == 1:
        put(x_out, pos[0])
        put(v_out, vel[0])
        return
    if ip[_I.uniform] != 0.0:
        u = (t - ip[_I.t0]) / ip[_I.h]
        if u <= 0:
            i, w = 0, 0.0
        elif u >= n - 1:
            i, w = n - 2, 1.0
        else:
            i = int(u)
            w = u - i
    else:
        i = np.searchsorted(tt, t, side="right") - 1
        if i < 0:
            i, w = 0, 0.0
        elif i >= n - 1:
            i, w = n - 2, 1.0
        else:
            w = (t - tt[i]) / (tt[i + 1] - tt[i])
    put(x_out, pos[i] + w * (pos[i + 1] - pos[i]))
    put(v_out, vel[i] + w * (vel[i + 1] - vel[i]))


@jit
def intention_sample(ip, t, x_out, v_out):
    """:func:`intention_at` at every time of ``t`` (n,) into ``(n, 3)`` arrays."""
    for k in range(t.shape[0]):
        intention_at(ip, t[k], x_out[k], v_out[k])


@jit
def arm_law(s, x, v, a, xh, vh, f_out):
    """``f = K (x_h − x) + D (v_h − v) − M a`` with the parameters in ``s`` (:data:`ARM_STATE`)."""
    M = s[_AS.mass].reshape((3, 3))
    D = s[_AS.damping].reshape((3, 3))
    K = s[_AS.stiffness].reshape((3, 3))
    put(f_out, mv(K, xh - x) + mv(D, vh - v) - mv(M, a))


@jit
def arm_force(p, s, ip, t, x, v, a, f_out):
    """The human's force on the object at time ``t`` for hand position / velocity /
    acceleration ``x, v, a`` (3,) each, base frame, into ``f_out`` (arm ``p``, intention
    ``ip``); the parameters in force go to ``s``."""
    arm_parameters(p, t, s)
    xh = np.empty(3)
    vh = np.empty(3)
    intention_at(ip, t, xh, vh)
    arm_law(s, x, v, a, xh, vh, f_out)


@jit
def arm_forces(p, s, ip, t, x, v, a, f_out):
    """:func:`arm_force` along a path: times ``t`` (n,), ``x, v, a`` (n, 3) into ``f_out``."""
    for k in range(t.shape[0]):
        arm_force(p, s, ip, t[k], x[k], v[k], a[k], f_out[k])


@jit
def coupling_apply(mj, cp, cs, ap, as_, ip, t):
    """Apply the human's force for the coming control period (hand state from MuJoCo)."""
    hb, hs = int(cp[_CP.hand_body]), int(cp[_CP.hand_site])
    vel6 = np.empty(6)
    mj_objectVelocity(mj.ptr[0], mj.ptr[1], np.int32(cp[_CP.obj_site]), np.int32(hs),
                      vel6.ctypes, np.int32(0))
    v = vel6[3:].copy()
    x = mj.site_xpos[hs].copy()
    a = cs[_CS.a]
    if cs[_CS.has_prev] != 0.0 and t > cs[_CS.t_prev]:
        a[:] = (v - cs[_CS.v_prev]) / (t - cs[_CS.t_prev])
    put(cs[_CS.v_prev], v)
    cs[_CS.t_prev] = t
    cs[_CS.has_prev] = 1.0
    put(cs[_CS.last_x], x)
    f = np.empty(3)
    arm_force(ap, as_, ip, t, x, v, a, f)
    m_arm = as_[_AS.mass]
    m_body = (m_arm[0] + m_arm[4] + m_arm[8]) / 3.0
    if m_body != mj.body_mass[hb]:          # the human's mass changed (parameter changes)
        mj.body_mass[hb] = m_body
    cs[_CS.m_body] = m_body
    # the point mass supplies −m_body a inside the physics step: add it back; what remains,
    # −(M − m_body) a, is the anisotropy of the arm mass (zero for an isotropic arm)
    f += m_body * a
    put(cs[_CS.muscle], f)
    xf = mj.xfrc[hb]
    xf[:3] = f
    xf[2] += m_body * cp[_CP.gravity]       # the human holds their own arm
    xf[3:] = 0.0


@jit
def coupling_read(mj, cp, cs):
    """After the period: the force the human applies to the object (base frame) from the hand's
    force sensor (which reads the object's force on the hand, in the hand-site frame)."""
    hs, adr = int(cp[_CP.hand_site]), int(cp[_CP.hand_sadr])
    R = mj.site_xmat[hs].reshape((3, 3))
    cs[_CS.interaction] = -mv(R, mj.sensordata[adr:adr + 3])
