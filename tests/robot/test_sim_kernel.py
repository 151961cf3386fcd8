"""The compiled simulation cycle (robot/_sim_kernel.py) equals the Python SimBackend + the
human's HumanCoupling bit for bit: two copies of a scenario, one stepped by the Python classes,
one by the kernels, fed the same commanded poses, compared every cycle."""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.human.arm import HumanArm, Intention
from cocarry.robot._sim_kernel import (
    FS_A,
    FS_IKERR,
    FS_MUSCLE,
    FS_QDDES,
    FS_QDES,
    FS_TAU,
    FSTATE,
    ISTATE,
    STATE_SIZE,
    WORLD_SIZE,
    _gemv,
    pack_sim,
    sim_command_pose,
    sim_read,
    sim_wait_period,
    unpack_sim,
)
from cocarry.robot.sim_backend import SimBackend
from cocarry.system.runner import attach_human, build_run
from cocarry.system.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


@functools.cache
def _scenario():
    return load_scenario(REPO / "scenarios" / "thesis_ch6.toml")


def _pair(scen=None, backend_kw=None, tweak=None):
    """Two identical started (model, backend, pipeline, n, human) of a scenario. ``backend_kw``
    rebuilds the backend with changed arguments; ``tweak(model, backend, human)`` runs before
    ``start``."""
    scen = scen or _scenario()
    out = []
    for _ in range(2):
        model, backend, pipeline, n = build_run(scen)
        if backend_kw is not None:
            kw = dict(dt=backend.dt, substeps=backend.substeps, payload_mass=backend.payload_mass,
                      payload_com=backend.payload_com, kp=backend.kp, kd=backend.kd,
                      wrench_noise=backend._noise, q_seed=backend.q_seed)
            kw.update(backend_kw)
            backend = SimBackend(model, backend.home_position, backend.home_quat, **kw)
        human = attach_human(scen, model, backend, n)
        if tweak is not None:
            tweak(model, backend, human)
        state = backend.start()
        out.append((model, backend, pipeline, n, human, state))
    return out


def _same_read(sa, state, k):
    """The Python backend's read() equals the kernel's state vector."""
    ref = np.concatenate([[sa.t], sa.q, sa.qd, sa.tcp_position, sa.tcp_quat, sa.wrench])
    assert np.array_equal(ref, state), (k, "read", ref - state)


def _compare(A, hA, dB, sim, world, k):
    """After a period: every output and relevant state of the Python side (A, hA) equals the
    kernels'."""
    c = hA.coupling
    refw = np.concatenate([c.last_x, c.interaction_force(A.data), A.q_desired])
    assert np.array_equal(refw, world), (k, "world", refw - world)
    dA = A.data
    for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "actuator_force", "sensordata",
                 "site_xpos", "site_xmat", "qacc"):
        assert np.array_equal(getattr(dA, name), getattr(dB, name)), (k, name)
    fs, ist = sim[FSTATE], sim[ISTATE]
    assert np.array_equal(fs[FS_QDES:FS_QDES + 6], A._q_des), (k, "q_des")
    assert np.array_equal(fs[FS_QDDES:FS_QDDES + 6], A._qd_des), (k, "qd_des")
    assert np.array_equal(fs[FS_TAU:FS_TAU + 6], A.tau), (k, "tau")
    assert fs[FS_IKERR] == A.last_ik_error, (k, "last_ik_error")
    assert np.array_equal(fs[FS_A:FS_A + 3], c._a), (k, "hand acceleration")
    assert np.array_equal(fs[FS_MUSCLE:FS_MUSCLE + 3], c.muscle_force), (k, "muscle force")
    assert (ist[0], ist[1], ist[2]) == (A._cycle, A.ik_failures, A.torque_saturated), k


def _replay(pair, poses=None, n=None, closed_loop=True, fast=True, perturb=None):
    """Step both sides; poses from A's pipeline (closed loop) or from ``poses(k, state)``;
    ``perturb(k, data_A, data_B)`` runs before the physics of cycle ``k``. ``fast``: the
    kernels' defaults (``mj_step2`` first, no sensors in the physics steps, no collision
    detection); else the Python backend's exact MuJoCo calls."""
    (_, A, pA, nA, hA, stA), (_, B, _, _, hB, _) = pair
    n = nA if n is None else n
    pA.reset(stA)
    sim = pack_sim(B, hB, n, reuse_forward=fast, substep_sensors=not fast, skip_collision=fast)
    assert sim[13][23] == sim[13][24] == int(fast)
    assert sim[13][26] == int(fast) * int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    flags = B.model.opt.disableflags
    state, world = np.zeros(STATE_SIZE), np.zeros(WORLD_SIZE)
    statuses = []
    for k in range(n):
        sa = A.read()
        sim_read(sim, state)
        _same_read(sa, state, k)
        if closed_loop:
            out = pA.step(sa)
            p, q = np.asarray(out.p_c, float), np.asarray(out.q_c, float)
        else:
            p, q = poses(k, sa)
        A.command_pose(p, q)
        failed = sim_command_pose(sim, p, q)
        if perturb is not None:
            perturb(k, A.data, B.data)
        A.wait_period()
        statuses.append((failed, sim_wait_period(sim, world)))
        _compare(A, hA, B.data, sim, world, k)
        assert B.model.opt.disableflags == flags
    return A, sim, statuses


def test_gemv_is_numpys_matmul():
    """The dgemv wrapper reproduces numpy's ``@`` for the two layouts the backend uses."""
    from cocarry._mujoco_c import numpy_gemv_args

    rng = np.random.default_rng(3)
    g3 = np.array(numpy_gemv_args(np.zeros((3, 3))), np.int64)
    jac = np.zeros((3, 7))
    gj = np.array(numpy_gemv_args(jac[:, :6].T), np.int64)
    y3, y6 = np.zeros(3), np.zeros(6)
    for _ in range(500):
        R = rng.standard_normal(9) * rng.uniform(0.1, 100)
        x = rng.standard_normal(3) * rng.uniform(0.1, 100)
        _gemv(g3, R, x, y3)
        assert np.array_equal(y3, R.reshape(3, 3) @ x)
        jac[:] = rng.standard_normal((3, 7))
        _gemv(gj, jac, x, y6)
        assert np.array_equal(y6, jac[:, :6].T @ x)


@pytest.mark.parametrize("fast", [True, False])
def test_replay_thesis_ch6_closed_loop_bit_identical(fast):
    """The whole thesis-ch6 run (3500 cycles, the Python pipeline closing the loop on the
    Python side, its poses fed to both): every state equal at every cycle."""
    pair = _pair()
    A, sim, statuses = _replay(pair, fast=fast)
    assert A._cycle == pair[0][3] == sim[ISTATE][0]
    assert all(s == (0, 0) for s in statuses)


@pytest.mark.parametrize("fast", [True, False])
def test_replay_rare_branches_ik_failure_saturation_nan_target(fast):
    """Pose jumps the IK cannot follow (failures counted), the torque limit (saturation counted)
    and a non-finite target (IK keeps the seed), on a backend without noise."""
    pair = _pair(backend_kw={"wrench_noise": None})
    p0 = pair[0][5].tcp_position.copy()
    q0 = pair[0][5].tcp_quat.copy()
    qrot = np.array([np.cos(0.4), np.sin(0.4), 0.0, 0.0])

    def poses(k, state):
        if k < 20:
            return p0, q0
        if k < 80:
            return p0 + np.array([0.3, -0.2, 0.25]), qrot       # far: IK fails, torque limit
        if k == 80:
            return np.array([np.nan, 0.0, 0.0]), q0
        return p0, q0

    A, sim, statuses = _replay(pair, poses, n=160, closed_loop=False, fast=fast)
    assert A.ik_failures > 10 and A.torque_saturated > 0
    assert sum(s[0] for s in statuses) == A.ik_failures


def test_replay_rne_gravity_and_no_payload():
    """Links without gravcomp (gravity from mj_rne) and a zero configured payload."""
    def no_gravcomp(model, backend, human):
        ids = [model.body(f"{n}_link").id for n in
               ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")]
        model.body_gravcomp[ids] = 0.0
        backend._link_gravcomp = False

    pair = _pair(tweak=no_gravcomp)
    assert not pair[0][1]._link_gravcomp
    _replay(pair, n=300)
    _replay(_pair(tweak=no_gravcomp), n=300, fast=False)
    _replay(_pair(backend_kw={"payload_mass": 0.0}), n=300)


def test_replay_bad_velocity_resets_like_mj_step(tmp_path, monkeypatch):
    """A non-finite velocity before a period: MuJoCo's check resets the data inside mj_step;
    the kernel (which then takes the plain mj_step path) does the same."""
    monkeypatch.chdir(tmp_path)         # MuJoCo writes its warning to MUJOCO_LOG.TXT
    def perturb(k, dA, dB):
        if k == 40:
            dA.qvel[2] = dB.qvel[2] = np.nan

    for fast in (True, False):
        A, _, _ = _replay(_pair(), n=120, perturb=perturb, fast=fast)
        assert A.data.time < 0.2          # reset to t = 0 at cycle 40


def test_replay_non_uniform_intention():
    """A non-uniformly sampled intention (Intention's searchsorted branch)."""
    def jitter(model, backend, human):
        it = human.coupling.human.intention
        t = it.t + 1e-4 * np.sin(np.arange(len(it.t)))
        t[0] = it.t[0]

        class _Src:
            pass

        src = _Src()
        src.t, src.position, src.velocity = t, it.pos, it.vel
        human.coupling.human.intention = Intention(src)
        assert not human.coupling.human.intention._uniform

    _replay(_pair(tweak=jitter), n=600)


def test_contact_disabled_changes_nothing():
    """No geom of the scene can collide, so switching collision detection off in the model
    leaves every simulated value bit-identical (it only saves time); the Python side keeps it
    on, the kernel side has it off in the model (the kernels' exact-calls mode)."""
    pair = _pair()
    mB = pair[1][0]
    assert np.all(mB.geom_contype == 0) and np.all(mB.geom_conaffinity == 0)
    assert mB.npair == 0 and mB.nflex == 0
    mB.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    _replay(pair, n=800, fast=False)


def test_reuse_forward_off_where_mj_step2_is_not_the_second_half():
    (_, _, _, _, _, _), (m, B, _, n, hB, _) = _pair()
    assert pack_sim(B, hB, n)[13][23] == 1
    assert pack_sim(B, hB, n, reuse_forward=False)[13][23] == 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    assert pack_sim(B, hB, n)[13][23] == 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    mujoco.set_mjcb_control(lambda model, data: None)
    try:
        assert pack_sim(B, hB, n)[13][23] == 0
    finally:
        mujoco.set_mjcb_control(None)


def test_skip_collision_only_when_no_contact_is_possible():
    """A geom that could collide keeps collision detection on."""
    def collide(model, backend, human):
        model.geom_contype[0] = model.geom_conaffinity[0] = 1

    (_, _, _, _, _, _), (_, B, _, n, hB, _) = _pair(tweak=collide)
    assert pack_sim(B, hB, n)[13][26] == 0


def test_unpack_lets_python_continue_where_the_kernels_stopped():
    """Kernels for 300 cycles, state written back, the Python backend for 150 more: equal to
    the Python-only run at every cycle (a mid-run fallback, and the counters for the metrics)."""
    (_, A, pA, _, hA, stA), (_, B, _, _, hB, _) = _pair()
    pA.reset(stA)
    sim = pack_sim(B, hB, 450)
    state, world = np.zeros(STATE_SIZE), np.zeros(WORLD_SIZE)
    for k in range(450):
        sa = A.read()
        if k < 300:
            sim_read(sim, state)
            _same_read(sa, state, k)
        else:
            sb = B.read()
            _same_read(sa, np.concatenate([[sb.t], sb.q, sb.qd, sb.tcp_position, sb.tcp_quat,
                                           sb.wrench]), k)
        out = pA.step(sa)
        p, q = np.asarray(out.p_c, float), np.asarray(out.q_c, float)
        A.command_pose(p, q)
        A.wait_period()
        if k < 300:
            sim_command_pose(sim, p, q)
            sim_wait_period(sim, world)
            if k == 299:
                unpack_sim(sim, B, hB)
            _compare(A, hA, B.data, sim, world, k)
        else:
            B.command_pose(p, q)
            B.wait_period()
            _compare_python(A, hA, B, hB, k)


def test_pack_mid_run_continues_the_python_state():
    """Both sides Python for 200 cycles, then B packed and continued by the kernels: equal to
    the Python run (pack copies every piece of state: targets, counters, finite differences)."""
    (_, A, pA, _, hA, stA), (_, B, _, _, hB, _) = _pair()
    pA.reset(stA)
    for _ in range(200):
        out = pA.step(A.read())
        B.read()
        for X in (A, B):
            X.command_pose(out.p_c, out.q_c)
            X.wait_period()
    sim = pack_sim(B, hB, 200)
    state, world = np.zeros(STATE_SIZE), np.zeros(WORLD_SIZE)
    for k in range(200, 400):
        sa = A.read()
        sim_read(sim, state)
        _same_read(sa, state, k)
        out = pA.step(sa)
        p, q = np.asarray(out.p_c, float), np.asarray(out.q_c, float)
        A.command_pose(p, q)
        sim_command_pose(sim, p, q)
        A.wait_period()
        sim_wait_period(sim, world)
        _compare(A, hA, B.data, sim, world, k)


def _compare_python(A, hA, B, hB, k):
    for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "actuator_force", "sensordata"):
        assert np.array_equal(getattr(A.data, name), getattr(B.data, name)), (k, name)
    cA, cB = hA.coupling, hB.coupling
    assert np.array_equal(cA.last_x, cB.last_x) and np.array_equal(cA._a, cB._a), k
    assert np.array_equal(A.q_desired, B.q_desired) and np.array_equal(A.tau, B.tau), k
    assert (A._cycle, A.ik_failures, A.torque_saturated) == \
        (B._cycle, B.ik_failures, B.torque_saturated), k


def test_pack_rejects_unsupported():
    (_, b, _, n, h, _), _ = _pair()
    with pytest.raises(CocarryError, match="n must be"):
        pack_sim(b, h, -1)
    b.acceleration_feedforward = True
    with pytest.raises(CocarryError, match="acceleration_feedforward"):
        pack_sim(b, h, n)
    b.acceleration_feedforward = False
    c = h.coupling
    arm = c.human
    c.human = HumanArm(mass=2.0, damping=40.0, stiffness=400.0, grip=(2000.0, 20.0))
    with pytest.raises(CocarryError, match="grip"):
        pack_sim(b, h, n)
    full = np.array([[400.0, 50.0, 0.0], [50.0, 400.0, 0.0], [0.0, 0.0, 400.0]])
    c.human = HumanArm(mass=2.0, damping=40.0, stiffness=full)
    with pytest.raises(CocarryError, match="non-diagonal"):
        pack_sim(b, h, n)
    c.human = HumanArm(mass=2.0, damping=40.0, stiffness=400.0,
                       intention=lambda t: (np.zeros(3), np.zeros(3)))
    with pytest.raises(CocarryError, match="callable"):
        pack_sim(b, h, n)
    c.human = arm
    b.world_hook = None
    with pytest.raises(CocarryError, match="world hook"):
        pack_sim(b, h, n)
    b.world_hook = c
    b.stop()
    with pytest.raises(CocarryError, match="not running"):
        pack_sim(b, h, n)
    scen = _scenario().replace(human={"changes": [{"t": 1.0, "stiffness": 800.0}]})
    (_, b2, _, n2, h2, _), _ = _pair(scen)
    with pytest.raises(CocarryError, match="changes"):
        pack_sim(b2, h2, n2)
