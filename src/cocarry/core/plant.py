"""The simulated UR10e: inverse kinematics → joint PD + gravity compensation → MuJoCo physics.

One 2 ms cycle of the simulated robot, behind the robot-backend interface
(:class:`cocarry.robot.sim_backend.SimBackend` is the Python object over these functions):

* :func:`plant_read` — the state (:data:`~cocarry.core.state.ROBOT_STATE`) with the flange F/T
  sensor's wrench rotated to the base frame and signed as the *external* wrench on the tool (a
  payload at rest reads ``−m g``), plus the configured sensor noise and bias steps;
* :func:`plant_command` — damped-least-squares IK (:func:`cocarry.core.ik.ik_solve`, warm
  started, the joint target moving at most the joint-speed limit per cycle) to the compliant pose;
* :func:`plant_wait` — the simulated human's force (:mod:`cocarry.core.human`), then the joint
  servo input ``u = K_p q_d + K_d q̇_d + τ_g (+ M_arm(q) q̈_d)`` held over ``substeps`` physics
  steps (the six motors are MuJoCo affine servos ``τ = u − K_p q − K_d q̇``, torque-limited, so the
  PD runs inside every physics step), then ``mj_forward`` for the new state's sensors.

Gravity: in the co-carrying scene the links have ``gravcomp = 1`` (the engine applies the links'
``g(q)`` exactly); the payload's holding torque ``J_comᵀ m g`` is computed from the *configured*
payload, as the real robot does from its payload setting. Without link gravcomp the full
``g(q)`` comes from ``mj_rne``.

Three shortcuts skip MuJoCo work whose results are never used (flags in :data:`PLANT_PARAMS`):
``step2`` — the first physics step of a period is ``mj_step2`` (its position and velocity stages
were just computed by the previous period's closing ``mj_forward``); ``nosens`` — sensors are
computed only by that closing ``mj_forward``; ``nocoll`` — collision detection is off when no
geom can ever touch another (the co-carrying scene).

The MuJoCo arrays come as an :class:`MJ` tuple of views of the Python bindings' ``mjModel`` /
``mjData``; keep those objects alive while compiled code uses them.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .human import coupling_apply, coupling_read
from .ik import CHAIN, ik_solve
from .jit import jit
from .layout import Layout, dyn2, dynamic
from .mujoco_c import (
    mj_comPos,
    mj_crb,
    mj_forward,
    mj_fullM,
    mj_jac,
    mj_kinematics,
    mj_rne,
    mj_step,
    mj_step2,
    mju_isBad,
)
from .quat import mat_to_quat, quat_normalize
from .small import mtv, mv, put
from .state import ROBOT_STATE

__all__ = ["MJ", "PLANT_PARAMS", "PLANT_STATE", "plant_command", "plant_gravity", "plant_hold",
           "plant_read", "plant_wait"]

MJ = namedtuple("MJ", ["ptr", "time", "flags", "qpos", "qvel", "ctrl", "sensordata",
                       "actuator_force", "site_xpos", "site_xmat", "xpos", "xmat", "xfrc",
                       "body_mass", "arm_qpos"])
"""Views of the simulation's MuJoCo data: ``ptr`` int64 ``[mjModel*, mjData*, arm mjModel*,
arm mjData*]`` (the bare arm's model for the acceleration feed-forward, 0 when unused); ``time``
(1,) ``mjData.time``; ``flags`` (1,) int32 ``mjModel.opt.disableflags``; the ``mjData`` arrays
of the same names (``xfrc`` = ``xfrc_applied``, ``site_xmat``/``xmat`` rows of 9);
``body_mass`` of the model; ``arm_qpos`` the bare arm's ``qpos``."""

PLANT_PARAMS = Layout(
    "plant.params",
    dt=1, substeps=1, flange_site=1, flange_body=1, fs_adr=1, ts_adr=1, gravcomp=1, nv=1,
    nq=1, step2=1, nosens=1, sensbit=1, nocoll=1,
    payload_mass=1, payload_com=3, gravity=1,
    kp=6, kd=6, max_torque=6, act=6,
    ik_step=6, q_min=6, q_max=6, ik_tp2=1, ik_to2=1, ik_lambda_min=1, ik_lambda_max=1,
    ik_w_threshold=1, ik_max_step=1, ik_iterations=1, fail_position=1, fail_orientation=1,
    acc_ff=1, chain=CHAIN.size,
    noise=dynamic(2),               # (n, 6) sensor error added to the wrench read at cycle k
    bias=dynamic(2),                # (m, 4) rows [t, fx, fy, fz]: force offset from time t on
)
PLANT_STATE = Layout(
    "plant.state",
    cycle=1, ik_failures=1, torque_saturated=1, last_ik_error=1, manipulability=1,
    q_des=6, qd_des=6, qdd_des=6, tau=6,
)

_P = PLANT_PARAMS.ix
_S = PLANT_STATE.ix
_R = ROBOT_STATE.ix


@jit
def plant_read(mj, p, s, st):
    """The newest state into ``st`` (:data:`ROBOT_STATE`)."""
    fsite = int(p[_P.flange_site])
    R = mj.site_xmat[fsite].reshape((3, 3))
    sd = mj.sensordata
    fa, ta = int(p[_P.fs_adr]), int(p[_P.ts_adr])
    w = st[_R.wrench]
    w[:3] = -mv(R, sd[fa:fa + 3])
    w[3:] = -mv(R, sd[ta:ta + 3])
    noise = dyn2(p, _P.noise)
    if noise.shape[0] > 0:
        w += noise[int(s[_S.cycle]) % noise.shape[0]]
    t = mj.time[0]
    bias = dyn2(p, _P.bias)
    for r in range(bias.shape[0]):
        if t >= bias[r, 0] - 1e-9:
            w[:3] += bias[r, 1:]
    st[_R.t] = t
    put(st[_R.q], mj.qpos[:6])
    put(st[_R.qd], mj.qvel[:6])
    put(st[_R.tcp_position], mj.site_xpos[fsite])
    put(st[_R.tcp_quat], mat_to_quat(R))


@jit
def plant_command(mj, p, s, position, quat):
    """IK to the compliant pose (``position`` (3,), ``quat`` (4,) normalised here, base frame);
    the joint target moves at most ``ik_step`` per cycle. Returns 1 when the cycle counts as an
    IK failure (position error > ``fail_position`` or orientation error >
    ``fail_orientation``; a non-finite or zero target fails), else 0."""
    q_des = s[_S.q_des]
    q = q_des.copy()
    lo = np.maximum(p[_P.q_min], q - p[_P.ik_step])
    hi = np.minimum(p[_P.q_max], q + p[_P.ik_step])
    chain = p[_P.chain].copy()              # the same array types as IKSolver.solve's call
    _it, ep2, eo2, _lam, w = ik_solve(
        q, position.copy(), quat_normalize(quat), lo, hi, chain, p[_P.ik_tp2], p[_P.ik_to2],
        int(p[_P.ik_iterations]), np.bool_(False), p[_P.ik_lambda_min], p[_P.ik_lambda_max],
        p[_P.ik_w_threshold], p[_P.ik_max_step])
    pe = math.sqrt(ep2)
    s[_S.last_ik_error] = pe
    s[_S.manipulability] = w
    failed = 0
    if pe > p[_P.fail_position] or math.sqrt(eo2) > p[_P.fail_orientation]:
        s[_S.ik_failures] += 1.0
        failed = 1
    dt = p[_P.dt]
    qd = (q - q_des) / dt
    if p[_P.acc_ff] != 0.0:
        put(s[_S.qdd_des], (qd - s[_S.qd_des]) / dt)
    put(s[_S.qd_des], qd)
    put(q_des, q)
    return failed


@jit
def plant_gravity(mj, p):
    """Joint torques (6,) holding the arm: the configured payload's share (links with gravcomp),
    or the full ``g(q)`` from ``mj_rne`` (links without)."""
    out = np.zeros(6)
    m_ptr, d_ptr = mj.ptr[0], mj.ptr[1]
    nv = int(p[_P.nv])
    if p[_P.gravcomp] == 0.0:
        rne = np.zeros(nv)
        qsave = mj.qvel.copy()
        mj.qvel[:] = 0.0
        mj_rne(m_ptr, d_ptr, np.int32(0), rne.ctypes)
        mj.qvel[:] = qsave
        put(out, rne[:6])
        return out
    pm = p[_P.payload_mass]
    if pm <= 0.0:
        return out
    fb = int(p[_P.flange_body])
    point = mj.xpos[fb] + mv(mj.xmat[fb].reshape((3, 3)), p[_P.payload_com])
    jacp = np.zeros((3, nv))
    jacr = np.zeros((3, nv))
    mj_jac(m_ptr, d_ptr, jacp.ctypes, jacr.ctypes, point.ctypes, np.int32(fb))
    g = np.array([0.0, 0.0, -p[_P.gravity]])
    put(out, -mtv(jacp[:, :6], pm * g))
    return out


@jit
def _arm_inertia(mj, q):
    """The bare arm's joint-space inertia (6, 6) at ``q`` (what a real controller knows: no
    payload, no human)."""
    am, ad = mj.ptr[2], mj.ptr[3]
    mj.arm_qpos[:6] = q
    mj_kinematics(am, ad)
    mj_comPos(am, ad)
    mj_crb(am, ad)
    M = np.zeros((6, 6))
    mj_fullM(am, ad, M.ctypes)
    return M


@jit
def plant_hold(mj, p, s):
    """Servo input that holds the joint target at rest (``u = K_p q_d + τ_g``), then
    ``mj_forward`` (the start of a run: the first reading is the arm at rest)."""
    act = p[_P.act]
    u = p[_P.kp] * s[_S.q_des] + plant_gravity(mj, p)
    for i in range(6):
        mj.ctrl[int(act[i])] = u[i]
    mj_forward(mj.ptr[0], mj.ptr[1])


@jit
def plant_wait(mj, p, s, cp, cs, ap, as_, ip, has_human):
    """Advance the physics by one control period (the human's force first when
    ``has_human``). Returns 1 when a joint angle is not finite afterwards, else 0."""
    m_ptr, d_ptr = mj.ptr[0], mj.ptr[1]
    if has_human:
        coupling_apply(mj, cp, cs, ap, as_, ip, mj.time[0])
    u = p[_P.kp] * s[_S.q_des] + p[_P.kd] * s[_S.qd_des] + plant_gravity(mj, p)
    if p[_P.acc_ff] != 0.0:
        u += mv(_arm_inertia(mj, mj.qpos[:6].copy()), s[_S.qdd_des])
    act = p[_P.act]
    for i in range(6):
        mj.ctrl[int(act[i])] = u[i]
    flags0 = mj.flags[0]
    flags_fwd = flags0 | np.int32(p[_P.nocoll])          # collision detection off if possible
    if p[_P.nosens] != 0.0:
        mj.flags[0] = flags_fwd | np.int32(p[_P.sensbit])
    else:
        mj.flags[0] = flags_fwd
    first = 0
    if p[_P.step2] != 0.0:
        ok = True
        for i in range(int(p[_P.nq])):
            if mju_isBad(mj.qpos[i]) != 0:
                ok = False
        for i in range(int(p[_P.nv])):
            if mju_isBad(mj.qvel[i]) != 0:
                ok = False
        if ok:          # position + velocity stages are current: mj_step's second half
            mj_step2(m_ptr, d_ptr)
            first = 1
    for _ in range(first, int(p[_P.substeps])):
        mj_step(m_ptr, d_ptr)
    big = -math.inf
    tau = s[_S.tau]
    for i in range(6):
        tau[i] = mj.actuator_force[int(act[i])]
        e = abs(tau[i]) - p[_P.max_torque][i]
        if e > big:
            big = e
    if big >= -1e-9:
        s[_S.torque_saturated] += 1.0
    mj.flags[0] = flags_fwd
    mj_forward(m_ptr, d_ptr)
    mj.flags[0] = flags0
    s[_S.cycle] += 1.0
    if has_human:
        coupling_read(mj, cp, cs)
    for i in range(int(p[_P.nq])):
        if not math.isfinite(mj.qpos[i]):
            return 1
    return 0
