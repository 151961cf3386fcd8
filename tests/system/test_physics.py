"""The co-carrying scene and the payload compensation against closed-form statics."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry import GRAVITY
from cocarry.human.arm import HumanArm
from cocarry.human.coupling import HumanCoupling
from cocarry.robot.sim_backend import SimBackend
from cocarry.system import PayloadCompensation
from cocarry.system.scene import SceneSpec, build_scene

QUAT = np.array([0.5, 0.5, 0.5, 0.5])      # tool z along base +x
HOME = np.array([0.5, 0.0, 0.4])


def _rig(mass=3.0, length=1.0, human=None, kind="bar"):
    # without a human the hand is a negligible point mass (nobody holds it up)
    model = build_scene(SceneSpec(object_kind=kind, length=length, mass=mass,
                                  hand_mass=2.0 if human is not None else 1e-6,
                                  timestep=0.0005))
    be = SimBackend(model, HOME, QUAT, substeps=4, payload_mass=0.0 if kind == "massless"
                    else mass, payload_com=[0, 0, length / 2])
    coupling = None
    if human is not None:
        coupling = HumanCoupling(model, human)
        be.human = coupling
    return model, be, coupling


def _hold(be, cycles):
    st = be.start()
    for _ in range(cycles):
        be.command_pose(st.tcp_position, st.tcp_quat)
        be.wait_period()
    return be.read()


def test_sensor_reads_object_weight_and_its_torque_about_the_tcp():
    m, L = 3.0, 1.0
    _, be, _ = _rig(m, L)
    st = _hold(be, 200)
    # external wrench on the tool: weight down, torque r x F with r = L/2 along base +x
    assert st.wrench[:3] == pytest.approx([0, 0, -m * GRAVITY], abs=0.05)
    assert st.wrench[3:] == pytest.approx([0, m * GRAVITY * L / 2, 0], abs=0.05)
    assert np.linalg.norm(st.tcp_position - HOME) < 1e-3
    comp = PayloadCompensation(m, [0, 0, L / 2])
    assert comp(st.wrench, QUAT) == pytest.approx(np.zeros(6), abs=0.05)


def test_human_force_reaches_the_sensor_with_the_lever_torque():
    """The human pulls up with K * 0.01 m at the far end: the robot measures that force and
    the torque L x f on top of the weight (statics of the rigid bar)."""
    k, off = 500.0, 0.01
    L = 1.0
    hand0 = HOME + np.array([L, 0, 0])
    human = HumanArm(2.0, 30.0, k, intention=hand0 + np.array([0, 0, off]))
    _, be, coupling = _rig(3.0, L, human)
    st = _hold(be, 600)
    f_h = coupling.interaction
    x_hand, v_hand = coupling.hand_state(be.data)
    # at rest the force is the arm's spring on the remaining offset (the robot's joint PD
    # yields a few mm at the end of a 1 m lever, so not all of the 1 cm)
    assert np.linalg.norm(v_hand) < 1e-3
    assert f_h == pytest.approx(k * (hand0 + [0, 0, off] - x_hand), abs=0.05)
    assert f_h[2] > 0.3 * k * off
    comp = PayloadCompensation(3.0, [0, 0, L / 2])(st.wrench, st.tcp_quat)
    assert comp[:3] == pytest.approx(f_h, abs=0.1)
    lever = x_hand - st.tcp_position
    assert comp[3:] == pytest.approx(np.cross(lever, f_h), abs=0.1)


def test_massless_object_passes_the_human_force_unchanged():
    L = 0.8
    hand0 = HOME + np.array([L, 0, 0])
    human = HumanArm(1.0, 20.0, 300.0, intention=hand0 + np.array([0.0, 0.02, 0.0]))
    _, be, coupling = _rig(0.0, L, human, kind="massless")
    st = _hold(be, 600)
    f_h = coupling.interaction
    x_hand, _ = coupling.hand_state(be.data)
    assert f_h == pytest.approx(300.0 * (hand0 + [0, 0.02, 0] - x_hand), abs=0.05)
    assert f_h[1] > 3.0
    assert st.wrench[:3] == pytest.approx(f_h, abs=0.05)      # no payload to remove


def test_bad_home_pose_is_reported():
    from cocarry.errors import CocarryError

    model = build_scene(SceneSpec(timestep=0.0005))
    be = SimBackend(model, [3.0, 0.0, 0.4], QUAT, substeps=4)
    with pytest.raises(CocarryError, match="not reachable"):
        be.start()


def test_sim_backend_is_a_robot_backend_and_stops_safely():
    from cocarry.errors import CocarryError
    from cocarry.robot.backend import RobotBackend

    _, be, _ = _rig(3.0, 1.0)
    assert isinstance(be, RobotBackend)
    st = be.start()
    assert st.q.shape == (6,) and st.wrench.shape == (6,) and st.tcp_quat.shape == (4,)
    assert abs(be.dt - 0.002) < 1e-12
    be.stop()
    be.stop()                       # idempotent
    with pytest.raises(CocarryError, match="not running"):
        be.command_pose(st.tcp_position, st.tcp_quat)


def test_collision_detection_is_off_and_changes_nothing():
    # no geom of the scene can collide, so build_scene switches collision detection off; the
    # same scene with it on must simulate the same bits (a pushing human, 300 cycles)
    import mujoco

    bit = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    runs = []
    for contact_on in (False, True):
        arm = HumanArm(mass=2.0, damping=40.0, stiffness=400.0,
                       intention=np.array([0.0, 0.0, 0.05]))
        model, be, _c = _rig(human=arm)
        assert model.opt.disableflags & bit
        if contact_on:
            model.opt.disableflags &= ~bit
        st = _hold(be, 300)
        runs.append((be.data.qpos.copy(), be.data.qvel.copy(), st.wrench))
    for a, b in zip(runs[0], runs[1], strict=True):
        assert np.array_equal(a, b)
    assert np.linalg.norm(runs[0][2][:3]) > 1.0          # the human did push


def test_the_plant_period_is_a_plain_mj_step_loop_under_its_controls():
    # the compiled plant takes shortcuts (the first physics step of a period as mj_step2 after
    # the previous period's mj_forward, sensors only in the closing mj_forward, no collision
    # detection): replaying each period with MuJoCo's own plain loop — the same ctrl and applied
    # forces, mj_step x substeps, then mj_forward — must give the same state and sensors
    import mujoco

    arm = HumanArm(mass=2.0, damping=40.0, stiffness=400.0,
                   intention=np.array([0.05, -0.03, 0.04]))
    model, be, _c = _rig(human=arm)
    st = be.start()
    ref = mujoco.MjData(model)
    worst = 0.0
    for k in range(150):
        target = st.tcp_position + 0.002 * k * np.array([1.0, 0.5, -0.5]) / 150
        be.command_pose(target, st.tcp_quat)
        mujoco.mj_copyData(ref, model, be.data)           # the state before the period
        be.wait_period()
        ref.ctrl[:] = be.data.ctrl                         # what the plant held over it
        ref.qfrc_applied[:] = be.data.qfrc_applied
        ref.xfrc_applied[:] = be.data.xfrc_applied
        for _ in range(4):
            mujoco.mj_step(model, ref)
        mujoco.mj_forward(model, ref)
        for a, b in ((ref.qpos, be.data.qpos), (ref.qvel, be.data.qvel),
                     (ref.sensordata, be.data.sensordata)):
            worst = max(worst, float(np.max(np.abs(a - b))))
    assert worst < 1e-9, worst                          # measured: 0 (bit for bit)
    assert np.linalg.norm(be.read().tcp_position - st.tcp_position) > 1e-3   # it did move
