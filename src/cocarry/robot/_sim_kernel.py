"""The simulation side of one 2 ms cycle, compiled: sim backend + simulated human, in numba.

Mirrors (the Python code is the reference; this module must reproduce it bit for bit):

* :meth:`cocarry.robot.sim_backend.SimBackend.read` -> :func:`sim_read`;
* :meth:`~cocarry.robot.sim_backend.SimBackend.command_pose` -> :func:`sim_command_pose` (the
  compiled IK of :func:`cocarry.robot._chain.ik_solve`, called as
  :meth:`cocarry.robot.kinematics.IKSolver.solve` does);
* :meth:`~cocarry.robot.sim_backend.SimBackend.wait_period` with its world hook
  :meth:`cocarry.system.world.HumanCoupling.__call__` (and :meth:`cocarry.human.HumanArm.force`,
  three-parameter diagonal model with constant parameters, and
  :meth:`cocarry.human.arm.Intention.__call__` on the sampled intention), followed by
  :meth:`~cocarry.system.world.HumanCoupling.interaction_force` and ``last_x``, which
  :meth:`cocarry.system.runner.CycleRecorder.world` logs after the period
  -> :func:`sim_wait_period`.

The MuJoCo work is MuJoCo's C functions on the same ``mjModel``/``mjData``
(:mod:`cocarry._mujoco_c`), the numpy ``A @ x`` products are numpy's own BLAS ``dgemv`` call with
numpy's arguments, and the element-wise arithmetic is written in numpy's evaluation order, so the
kernels and the Python classes produce identical bits. Three shortcuts skip MuJoCo work whose
results are never used or always empty (see :func:`pack_sim`: ``reuse_forward``,
``substep_sensors``, ``skip_collision``; 23.9 -> 17.2 µs per cycle on thesis-ch6, bit-identical
by the replay tests; switch them off to make exactly the Python backend's calls).
``tests/robot/test_sim_kernel.py`` drives the Python backend + coupling and these kernels side
by side on two copies of the thesis-ch6 scenario and asserts equality of every state and output
at every cycle. ``benchmarks/bench_sim_kernel.py`` times them.

The kernels toggle bits of ``model.opt.disableflags`` (through a view of the C field) during
:func:`sim_wait_period` and restore them before it returns. numba caches the kernels with the
C symbol names of :mod:`cocarry._mujoco_c` (importing this module loads the libraries first).
Called from Python, each kernel call unboxes the whole ``sim`` tuple (~3.5 µs): call them from a
compiled driver.

Contract (the driver's cycle ``k``, as :func:`cocarry.system.runner.run_scenario`)::

    sim_read(sim, state)                  # state at t_k (backend.read())
    ... controller(state) -> p_c, q_c ...
    sim_command_pose(sim, p_c, q_c)       # backend.command_pose
    status = sim_wait_period(sim, world)  # backend.wait_period(); world = log entries of row k

``sim`` is the tuple from :func:`pack_sim` (it aliases the live ``MjData``: keep the
:class:`~cocarry.robot.sim_backend.SimBackend` alive while kernels use it). Layouts:

* ``state`` (:data:`STATE_SIZE` = 26,): ``[0]`` t, ``[1:7]`` q, ``[7:13]`` qd, ``[13:16]`` tcp
  position, ``[16:20]`` tcp quaternion [w, x, y, z], ``[20:26]`` wrench (force, torque; base
  frame, external wrench on the tool, sensor noise row ``k % n`` added) — the fields of
  :class:`~cocarry.robot.backend.RobotState`.
* ``world`` (:data:`WORLD_SIZE` = 12,): ``[0:3]`` hand position during the period (``last_x``,
  log ``hand``), ``[3:6]`` force human -> object after the period (log ``human_force``),
  ``[6:12]`` IK joint target (log ``q_ik``).
* counters: ``sim[ISTATE]`` int64 ``[cycle, ik_failures, torque_saturated, has_prev]``
  (``backend._cycle``, ``backend.ik_failures``, ``backend.torque_saturated``, whether the
  coupling has a previous velocity sample); ``sim[FSTATE]`` float64 (:data:`FS_*` slices):
  ``q_des``, ``qd_des``, ``tau`` (actuator torques of the last physics step), ``last_ik_error``,
  the coupling's ``t_prev``, ``v_prev``, ``a``, ``last_x``, ``muscle_force``.

Status codes: :func:`sim_command_pose` returns 1 when the cycle counted as an IK failure (the
Python backend's ``ik_failures`` rule), else 0; :func:`sim_wait_period` returns 1 when a joint
angle is not finite afterwards (the runner's "physics diverged" fault), else 0.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .. import GRAVITY
from .._mujoco_c import (
    dgemv,
    disableflags_view,
    mj_forward,
    mj_jac,
    mj_objectVelocity,
    mj_rne,
    mj_step,
    mj_step2,
    mju_isBad,
    mju_mat2Quat,
    mju_quat2Mat,
    numpy_gemv_args,
    time_view,
)
from ..core.jit import jit
from ..errors import CocarryError
from ._chain import ik_solve

__all__ = ["FSTATE", "ISTATE", "STATE_SIZE", "WORLD_SIZE", "pack_sim", "sim_command_pose",
           "sim_read", "sim_wait_period", "unpack_sim"]

STATE_SIZE = 26
WORLD_SIZE = 12

# ipar (int64 constants)
_I_FSITE, _I_FBODY, _I_FSADR, _I_TSADR = 0, 1, 2, 3
_I_HBODY, _I_HSITE, _I_HSADR, _I_SUB = 4, 5, 6, 7
_I_GRAVCOMP, _I_OBJSITE, _I_NV, _I_NQ = 8, 9, 10, 11
_I_UNIFORM, _I_STEP2, _I_NOSENS, _I_SENSBIT, _I_NOCOLL = 12, 23, 24, 25, 26
_I_G3 = 13          # 13..17: dgemv (order, trans, M, N, lda) of numpy's 3x3 C-array @ x
_I_GJ = 18          # 18..22: dgemv arguments of numpy's jacp[:, :6].T @ x
_N_IPAR = 27
# fpar (float64 constants)
_F_DT, _F_PMASS, _F_MBODY, _F_GRAV = 0, 1, 2, 3
_F_TP2, _F_TO2, _F_LMIN, _F_LMAX, _F_WTH, _F_MSTEP = 4, 5, 6, 7, 8, 9
_F_FAILP, _F_FAILO, _F_T0, _F_H = 10, 11, 12, 13
_N_FPAR = 14
# fstate slices
FS_QDES, FS_QDDES, FS_TAU = 0, 6, 12
FS_IKERR, FS_TPREV, FS_VPREV, FS_A, FS_LASTX, FS_MUSCLE = 18, 19, 20, 23, 26, 29
_N_FSTATE = 32
# istate
IS_CYCLE, IS_IKFAIL, IS_SAT, IS_HASPREV = 0, 1, 2, 3

# positions in the tuple returned by pack_sim (for drivers that read counters/state directly)
ISTATE = 27
FSTATE = 28


def pack_sim(backend, human, n: int, *, reuse_forward: bool = True,
             substep_sensors: bool = False, skip_collision: bool = True):
    """Arrays of a started :class:`~cocarry.robot.sim_backend.SimBackend` and its simulated
    human (:class:`cocarry.system.runner.SimulatedHuman`, installed as the backend's world
    hook) for the kernels of this module; ``n`` is the number of cycles the driver will run.

    Call after ``attach_human`` and ``backend.start()`` (the kernels continue from the
    backend's and coupling's current state; the Python objects must not be stepped any more,
    the kernels own the ``MjData`` from here on). Raises :class:`CocarryError` naming the
    unsupported feature for: acceleration feed-forward, a world hook other than the human's
    coupling, a human with parameter changes, a grip (five-parameter) model, full
    (non-diagonal) impedance matrices, a callable intention, an IK with error damping, or a
    backend not running. (A wrench-noise table shorter than ``n`` is fine: it wraps, as in
    the Python backend.)

    ``reuse_forward``: the first physics step of a period is ``mj_step2`` instead of
    ``mj_step`` (when no joint position/velocity is bad, MuJoCo's ``mj_checkPos`` /
    ``mj_checkVel`` condition; otherwise ``mj_step``). ``mj_step`` = ``mj_step1`` (checks, then the
    position and velocity stages) + ``mj_step2`` (actuation, acceleration, constraints,
    integration), and the position and velocity stages at the period's start were just
    computed, for the same ``qpos``/``qvel``, by the previous period's closing ``mj_forward``
    (the world hook and the servo input change only ``xfrc_applied`` and ``ctrl``, which enter
    after them). Saves ~3 µs of ~20 per cycle; the replay tests check that every value stays
    bit-identical. Off for the RK4 integrator (its ``mj_step2`` is an Euler step), with
    MuJoCo's sleeping enabled (untested) and when a MuJoCo control/passive callback is
    installed.

    ``substep_sensors``: compute MuJoCo's sensors in the physics steps too (the Python backend
    does; their values are overwritten by the closing ``mj_forward`` before anything reads
    them, and no sensor feeds the dynamics: the kernel sets ``mjDSBL_SENSOR`` in
    ``model.opt.disableflags`` during the steps and restores the flags before the closing
    ``mj_forward``). Default off: saves ~1.4 µs per cycle; bit-identical (replay tests). Always
    on for models with plugins (a plugin may read sensors).

    ``skip_collision``: when no contact can ever be made — every geom has ``contype =
    conaffinity = 0`` and the model has no explicit contact pairs and no flexes (true for the
    co-carrying scene) — the kernel sets ``mjDSBL_CONTACT`` during its MuJoCo calls (restored
    at the end of :func:`sim_wait_period`), skipping collision detection that finds nothing.
    Saves ~1.7 µs per cycle; bit-identical (replay tests against the Python backend, which
    runs collision detection).

    Returns the tuple (index: content)::

        0 mptr, 1 dptr (int addresses of mjModel / mjData)
        2 time (1,) view of mjData.time
        3 qpos (nq,), 4 qvel (nv,), 5 ctrl (nu,), 6 sensordata, 7 actuator_force (nu,)
        8 site_xpos (nsite, 3), 9 site_xmat (nsite, 9), 10 xpos (nbody, 3),
        11 xmat (nbody, 9), 12 xfrc_applied (nbody, 6)      -- all views of the MjData
        13 ipar int64 constants, 14 fpar float64 constants (private layout)
        15 act (6,) actuator ids, 16 kp, 17 kd, 18 max_torque, 19 ik_step (6,) each,
        20 q_min, 21 q_max (6,), 22 payload_com (3,), 23 g (3,),
        24 human (3, 3): rows stiffness, damping, mass diagonals
        25 chain: tuple (pre_R, pre_p, axis, anchor, q0, site_R, site_p) of the IK
        26 noise (n_noise, 6) (n_noise = 0: none)
        27 istate int64 (4,), 28 fstate float64 (32,)   -- see the module docstring
        29 intention: tuple (t (m,), pos (m, 3), vel (m, 3))
        30 work: tuple (jacp (3, nv), jacr (3, nv), rne (nv,), qvel_save (nv,), vel6 (6,),
           tmp (3, 3), lo (6,), hi (6,), q (6,), mat (9,), quat (4,), point (3,))
        31 flags (1,) int32 view of model.opt.disableflags
    """
    from ..human.arm import HumanArm
    from ..system.world import HumanCoupling

    if int(n) != n or n < 0:
        raise CocarryError(f"pack_sim: n must be a non-negative integer, got {n!r}")
    b = backend
    if not b._started or b._stopped:
        raise CocarryError("pack_sim: backend is not running (call start first)")
    if b.acceleration_feedforward:
        raise CocarryError("pack_sim: acceleration_feedforward is not supported by the compiled "
                           "simulation")
    c = human.coupling
    if not isinstance(c, HumanCoupling) or b.world_hook is not c:
        raise CocarryError("pack_sim: the backend's world hook must be the human's "
                           "HumanCoupling")
    arm = c.human
    if not isinstance(arm, HumanArm):
        raise CocarryError(f"pack_sim: unsupported human model {type(arm).__name__}")
    if arm.grip is not None:
        raise CocarryError("pack_sim: the five-parameter (grip) human model is not supported")
    if arm._changes:
        raise CocarryError("pack_sim: human parameter changes are not supported")
    base = arm._base
    for k in ("mass", "damping", "stiffness"):
        mat = base[k]
        if np.any(mat != np.diag(np.diag(mat))):
            raise CocarryError(f"pack_sim: a full (non-diagonal) human {k} matrix is not "
                               "supported")
    it = arm.intention
    if it._fn is not None:
        raise CocarryError("pack_sim: a callable intention is not supported (sampled only)")
    m, d = b.model, b.data
    m_body = float(np.mean(np.diag(base["mass"])))
    if c._params_cached is None or c._params_cached != m_body \
            or float(m.body_mass[c.body]) != m_body or c._m_body != m_body:
        raise CocarryError("pack_sim: the hand mass is not set up (pack after backend.start())")

    ipar = np.zeros(_N_IPAR, np.int64)
    ipar[_I_FSITE], ipar[_I_FBODY] = b._flange_site, b._flange_body
    ipar[_I_FSADR], ipar[_I_TSADR] = b._fs_adr, b._ts_adr
    ipar[_I_HBODY], ipar[_I_HSITE], ipar[_I_HSADR] = c.body, c.site, c._sadr
    ipar[_I_SUB] = b.substeps
    ipar[_I_GRAVCOMP] = int(b._link_gravcomp)
    ipar[_I_OBJSITE] = int(mujoco.mjtObj.mjOBJ_SITE)
    ipar[_I_NV], ipar[_I_NQ] = m.nv, m.nq
    ipar[_I_UNIFORM] = int(it._uniform)
    ipar[_I_STEP2] = int(bool(reuse_forward)
                         and m.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
                         and not m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
                         and mujoco.get_mjcb_control() is None
                         and mujoco.get_mjcb_passive() is None)
    ipar[_I_NOSENS] = int(not substep_sensors and m.nplugin == 0)
    ipar[_I_SENSBIT] = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    no_contact_possible = bool(np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
                               and m.npair == 0 and m.nflex == 0)
    ipar[_I_NOCOLL] = int(skip_collision and no_contact_possible) \
        * int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    ipar[_I_G3:_I_G3 + 5] = numpy_gemv_args(np.zeros((3, 3)))
    ipar[_I_GJ:_I_GJ + 5] = numpy_gemv_args(b._jacp[:, :6].T)

    ik = b._ik
    fpar = np.zeros(_N_FPAR)
    fpar[_F_DT], fpar[_F_PMASS], fpar[_F_MBODY], fpar[_F_GRAV] = \
        b.dt, b.payload_mass, m_body, GRAVITY
    fpar[_F_TP2] = float(ik.tol_position * ik.tol_position)
    fpar[_F_TO2] = float(ik.tol_orientation * ik.tol_orientation)
    if ik.damping != "manipulability":
        raise CocarryError("pack_sim: the IK must use manipulability damping")
    fpar[_F_LMIN], fpar[_F_LMAX] = ik.lambda_min, ik.lambda_max
    fpar[_F_WTH], fpar[_F_MSTEP] = ik.w_threshold, ik.max_step
    fpar[_F_FAILP], fpar[_F_FAILO] = 5e-3, 0.05
    fpar[_F_T0], fpar[_F_H] = it._t0, it._h

    f64 = np.ascontiguousarray
    ch = ik.robot.chain
    chain = (f64(ch.pre_R, float), f64(ch.pre_p, float), f64(ch.axis, float),
             f64(ch.anchor, float), f64(ch.q0, float), f64(ch.site_R, float),
             f64(ch.site_p, float))
    noise = np.zeros((0, 6)) if b._noise is None else f64(b._noise, float)
    hum = np.array([np.diag(base["stiffness"]), np.diag(base["damping"]),
                    np.diag(base["mass"])], float)
    step = np.broadcast_to(np.asarray(b._ik_max_step, float), (6,)).copy()

    istate = np.array([b._cycle, b.ik_failures, b.torque_saturated,
                       int(c._v_prev is not None)], np.int64)
    fstate = np.zeros(_N_FSTATE)
    fstate[FS_QDES:FS_QDES + 6] = b._q_des
    fstate[FS_QDDES:FS_QDDES + 6] = b._qd_des
    fstate[FS_TAU:FS_TAU + 6] = b.tau
    fstate[FS_IKERR] = b.last_ik_error
    if c._v_prev is not None:
        fstate[FS_TPREV] = c._t_prev
        fstate[FS_VPREV:FS_VPREV + 3] = c._v_prev
    fstate[FS_A:FS_A + 3] = c._a
    fstate[FS_LASTX:FS_LASTX + 3] = c.last_x
    fstate[FS_MUSCLE:FS_MUSCLE + 3] = c.muscle_force
    intention = (f64(it.t, float), f64(it.pos, float), f64(it.vel, float))
    nv = m.nv
    work = (np.zeros((3, nv)), np.zeros((3, nv)), np.zeros(nv), np.zeros(nv), np.zeros(6),
            np.zeros((3, 3)), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(9), np.zeros(4),
            np.zeros(3))
    flags = disableflags_view(m)
    return (int(m._address), int(d._address), time_view(d),
            d.qpos, d.qvel, d.ctrl, d.sensordata, d.actuator_force,
            d.site_xpos, d.site_xmat, d.xpos, d.xmat, d.xfrc_applied,
            ipar, fpar, f64(b._act, np.int64), f64(b.kp, float), f64(b.kd, float),
            f64(b.max_torque, float), step, f64(ik.robot.q_min, float),
            f64(ik.robot.q_max, float), f64(b.payload_com, float), f64(b._g, float), hum,
            chain, noise, istate, fstate, intention, work, flags)


def unpack_sim(sim, backend, human) -> None:
    """Write the kernels' state back into the Python objects :func:`pack_sim` packed (the
    backend's joint targets, torques, counters and cycle; the coupling's finite-difference
    state, ``last_x`` and muscle force), so the Python classes can continue the run — or report
    ``ik_failures`` / ``torque_saturated`` — exactly where the kernels stopped (the ``MjData``
    is shared and already current)."""
    fs, ist = sim[FSTATE], sim[ISTATE]
    b, c = backend, human.coupling
    b._q_des[:] = fs[FS_QDES:FS_QDES + 6]
    b._qd_des[:] = fs[FS_QDDES:FS_QDDES + 6]
    b.tau = fs[FS_TAU:FS_TAU + 6].copy()
    b.last_ik_error = float(fs[FS_IKERR])
    b._cycle, b.ik_failures, b.torque_saturated = (int(v) for v in ist[:3])
    if ist[IS_HASPREV]:
        c._v_prev = fs[FS_VPREV:FS_VPREV + 3].copy()
        c._t_prev = float(fs[FS_TPREV])
    c._a = fs[FS_A:FS_A + 3].copy()
    c.last_x = fs[FS_LASTX:FS_LASTX + 3].copy()
    c.muscle_force[:] = fs[FS_MUSCLE:FS_MUSCLE + 3]


@jit
def _gemv(g, a, x, y):
    """``y = A @ x`` exactly as numpy computes it (numpy's dgemv with the arguments in
    ``g = (order, trans, M, N, lda)``, see :func:`cocarry._mujoco_c.numpy_gemv_args`)."""
    dgemv(np.int32(g[0]), np.int32(g[1]), g[2], g[3], 1.0, a.ctypes, g[4], x.ctypes, 1, 0.0,
          y.ctypes, 1)


@jit
def sim_read(sim, state):
    """:meth:`SimBackend.read` into ``state`` (:data:`STATE_SIZE`,; layout in the module
    docstring)."""
    (_mptr, _dptr, time, qpos, qvel, _ctrl, sd, _af, site_xpos, site_xmat, _xpos, _xmat,
     _xfrc, ipar, _fpar, _act, _kp, _kd, _mt, _step, _qmin, _qmax, _com, _g, _hum, _chain,
     noise, istate, _fstate, _intention, work, _flags) = sim
    tmp = work[5]
    fs = ipar[_I_FSITE]
    g3 = ipar[_I_G3:_I_G3 + 5]
    R = site_xmat[fs]
    f = tmp[0]
    tq = tmp[1]
    fa, ta = ipar[_I_FSADR], ipar[_I_TSADR]
    _gemv(g3, R, sd[fa:fa + 3], f)
    _gemv(g3, R, sd[ta:ta + 3], tq)
    state[0] = time[0]
    for i in range(6):
        state[1 + i] = qpos[i]
        state[7 + i] = qvel[i]
    for i in range(3):
        state[13 + i] = site_xpos[fs, i]
        state[20 + i] = -f[i]
        state[23 + i] = -tq[i]
    nn = noise.shape[0]
    if nn > 0:
        row = istate[IS_CYCLE] % nn
        for i in range(6):
            state[20 + i] += noise[row, i]
    q = work[10]
    mju_mat2Quat(q.ctypes, R.ctypes)
    for i in range(4):
        state[16 + i] = q[i]


@jit
def sim_command_pose(sim, position, quat):
    """:meth:`SimBackend.command_pose` to ``position`` (3,) and ``quat`` (4,) [w, x, y, z]
    (base frame). Returns 1 when the cycle counts as an IK failure, else 0."""
    (_mptr, _dptr, _time, _qpos, _qvel, _ctrl, _sd, _af, _sxpos, _sxmat, _xpos, _xmat,
     _xfrc, _ipar, fpar, _act, _kp, _kd, _mt, step, qmin, qmax, _com, _g, _hum, chain,
     _noise, istate, fstate, _intention, work, _flags) = sim
    pre_R, pre_p, axis, anchor, q0, site_R, site_p = chain
    lo, hi, q, mat, qt, pos = work[6], work[7], work[8], work[9], work[10], work[11]
    qt4 = np.empty(4)
    for i in range(4):
        qt4[i] = quat[i]
    # quat_to_mat (mju_quat2Mat), then IKSolver.solve's mju_mat2Quat of that matrix
    mju_quat2Mat(mat.ctypes, qt4.ctypes)
    mju_mat2Quat(qt.ctypes, mat.ctypes)
    for i in range(3):
        pos[i] = position[i]
    for j in range(6):
        qj = fstate[FS_QDES + j]
        q[j] = qj
        lo[j] = max(qmin[j], qj - step[j])
        hi[j] = min(qmax[j], qj + step[j])
    _it, ep2, eo2, _lam, _w = ik_solve(
        q, pos, qt, lo, hi, pre_R, pre_p, axis, anchor, q0, site_R, site_p,
        fpar[_F_TP2], fpar[_F_TO2], 4, False, fpar[_F_LMIN], fpar[_F_LMAX], fpar[_F_WTH],
        fpar[_F_MSTEP])
    pe = math.sqrt(ep2)
    oe = math.sqrt(eo2)
    fstate[FS_IKERR] = pe
    failed = 0
    if pe > fpar[_F_FAILP] or oe > fpar[_F_FAILO]:
        istate[IS_IKFAIL] += 1
        failed = 1
    dt = fpar[_F_DT]
    for j in range(6):
        fstate[FS_QDDES + j] = (q[j] - fstate[FS_QDES + j]) / dt
        fstate[FS_QDES + j] = q[j]
    return failed


@jit
def _intention(t, it_t, it_pos, it_vel, uniform, t0, h, j):
    """``Intention.__call__(t)`` component ``j``: (x_h[j], v_h[j])."""
    n = it_t.shape[0]
    if n == 1:
        return it_pos[0, j], it_vel[0, j]
    if uniform:
        u = (t - t0) / h
        if u <= 0:
            return it_pos[0, j], it_vel[0, j]
        if u >= n - 1:
            return it_pos[n - 1, j], it_vel[n - 1, j]
        i = int(u)
        w = u - i
    else:
        i = np.searchsorted(it_t, t, side="right") - 1
        if i < 0:
            return it_pos[0, j], it_vel[0, j]
        if i >= n - 1:
            return it_pos[n - 1, j], it_vel[n - 1, j]
        w = (t - it_t[i]) / (it_t[i + 1] - it_t[i])
    return (it_pos[i, j] + w * (it_pos[i + 1, j] - it_pos[i, j]),
            it_vel[i, j] + w * (it_vel[i + 1, j] - it_vel[i, j]))


@jit
def sim_wait_period(sim, world):
    """:meth:`SimBackend.wait_period` with the human's world hook, then the log's world
    entries into ``world`` (:data:`WORLD_SIZE`,; layout in the module docstring). Returns 1 when
    a joint angle is not finite afterwards, else 0."""
    (mptr, dptr, time, qpos, qvel, ctrl, sd, af, site_xpos, site_xmat, xpos, xmat,
     xfrc, ipar, fpar, act, kp, kd, max_torque, _step, _qmin, _qmax, com, g, hum, _chain,
     _noise, istate, fstate, intention, work, flags) = sim
    jacp, jacr, rne, qsave, vel6, tmp = work[0], work[1], work[2], work[3], work[4], work[5]
    point = work[11]
    it_t, it_pos, it_vel = intention
    g3 = ipar[_I_G3:_I_G3 + 5]
    # ---- world hook: HumanCoupling.__call__(model, data, data.time)
    t = time[0]
    hs, hb = ipar[_I_HSITE], ipar[_I_HBODY]
    mj_objectVelocity(mptr, dptr, np.int32(ipar[_I_OBJSITE]), np.int32(hs), vel6.ctypes,
                      np.int32(0))
    if istate[IS_HASPREV] != 0 and t > fstate[FS_TPREV]:
        dtp = t - fstate[FS_TPREV]
        for j in range(3):
            fstate[FS_A + j] = (vel6[3 + j] - fstate[FS_VPREV + j]) / dtp
    for j in range(3):
        fstate[FS_VPREV + j] = vel6[3 + j]
    fstate[FS_TPREV] = t
    istate[IS_HASPREV] = 1
    m_body = fpar[_F_MBODY]
    uniform = ipar[_I_UNIFORM] != 0
    t0, h = fpar[_F_T0], fpar[_F_H]
    for j in range(3):
        x = site_xpos[hs, j]
        v = vel6[3 + j]
        a = fstate[FS_A + j]
        fstate[FS_LASTX + j] = x
        xh, vh = _intention(t, it_t, it_pos, it_vel, uniform, t0, h, j)
        # HumanArm.force (diagonal): k (xh - x) + d (vh - v) - m a; then + m_body a
        f = hum[0, j] * (xh - x) + hum[1, j] * (vh - v) - hum[2, j] * a
        f = f + m_body * a
        fstate[FS_MUSCLE + j] = f
        xfrc[hb, j] = f
    xfrc[hb, 2] += m_body * fpar[_F_GRAV]
    for j in range(3, 6):
        xfrc[hb, j] = 0.0
    # ---- servo input u = kp q_des + kd qd_des + gravity_torque()
    grav = work[8]          # reuse: (6,) (command_pose is done for this cycle)
    nv = ipar[_I_NV]
    if ipar[_I_GRAVCOMP] == 0:
        for i in range(nv):
            rne[i] = 0.0
            qsave[i] = qvel[i]
            qvel[i] = 0.0
        mj_rne(mptr, dptr, np.int32(0), rne.ctypes)
        for i in range(nv):
            qvel[i] = qsave[i]
        for i in range(6):
            grav[i] = rne[i]
    elif fpar[_F_PMASS] <= 0:
        for i in range(6):
            grav[i] = 0.0
    else:
        fb = ipar[_I_FBODY]
        rc = tmp[0]
        _gemv(g3, xmat[fb], com, rc)
        for i in range(3):
            point[i] = xpos[fb, i] + rc[i]
        mj_jac(mptr, dptr, jacp.ctypes, jacr.ctypes, point.ctypes, np.int32(fb))
        mg = tmp[1]
        pm = fpar[_F_PMASS]
        for i in range(3):
            mg[i] = pm * g[i]
        gj = ipar[_I_GJ:_I_GJ + 5]
        jt = work[6]        # reuse lo (6,): command_pose is done for this cycle
        _gemv(gj, jacp, mg, jt)
        for i in range(6):
            grav[i] = -jt[i]
    for i in range(6):
        u = kp[i] * fstate[FS_QDES + i] + kd[i] * fstate[FS_QDDES + i]
        ctrl[act[i]] = u + grav[i]
    flags0 = flags[0]
    flags_fwd = flags0 | np.int32(ipar[_I_NOCOLL])     # collision detection off if possible
    if ipar[_I_NOSENS] != 0:
        flags[0] = flags_fwd | np.int32(ipar[_I_SENSBIT])
    else:
        flags[0] = flags_fwd
    first = 0
    if ipar[_I_STEP2] != 0:
        ok = True
        for i in range(ipar[_I_NQ]):
            if mju_isBad(qpos[i]) != 0:
                ok = False
        for i in range(nv):
            if mju_isBad(qvel[i]) != 0:
                ok = False
        if ok:          # position + velocity stages are current: mj_step's second half
            mj_step2(mptr, dptr)
            first = 1
    for _ in range(first, ipar[_I_SUB]):
        mj_step(mptr, dptr)
    big = -math.inf
    nan = False
    for i in range(6):
        tau = af[act[i]]
        fstate[FS_TAU + i] = tau
        e = abs(tau) - max_torque[i]
        if e != e:
            nan = True
        elif e > big:
            big = e
    if not nan and big >= -1e-9:     # np.max propagates NaN (then no count)
        istate[IS_SAT] += 1
    flags[0] = flags_fwd
    mj_forward(mptr, dptr)
    flags[0] = flags0
    istate[IS_CYCLE] += 1
    # ---- log entries: last_x, interaction_force(data), q_desired
    hsa = ipar[_I_HSADR]
    fr = tmp[2]
    _gemv(g3, site_xmat[hs], sd[hsa:hsa + 3], fr)
    for j in range(3):
        world[j] = fstate[FS_LASTX + j]
        world[3 + j] = -fr[j]
    for i in range(6):
        world[6 + i] = fstate[FS_QDES + i]
    for i in range(ipar[_I_NQ]):
        if not math.isfinite(qpos[i]):
            return 1
    return 0
