"""The generated UR10e model against the published table, closed-form DH and ur_analytic_ik."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.robot import ur10e
from cocarry.robot import ur10e_model as um
from cocarry.robot.kinematics import RobotModel

Q_CHECK = np.array([0, -np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, 0])


def dh_frames(q):
    """Base-frame poses of DH frames 0..6 by the closed-form classic-DH product (no MuJoCo)."""
    frames = [np.eye(4)]
    for i in range(6):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(um.DH_ALPHA[i]), np.sin(um.DH_ALPHA[i])
        a, d = um.DH_A[i], um.DH_D[i]
        frames.append(frames[-1] @ np.array([[ct, -st * ca, st * sa, a * ct],
                                             [st, ct * ca, -ct * sa, a * st],
                                             [0, sa, ca, d], [0, 0, 0, 1]]))
    return frames


def dh_fk(q):
    """Closed-form classic-DH product T_01 ... T_56 (independent of MuJoCo)."""
    return dh_frames(q)[-1]


def dh_gravity(q, g=9.81, extra=None):
    """Gravity torque from the DH frames and the CoM table by the virtual-work principle."""
    frames = dh_frames(q)
    masses = list(um.LINK_MASS)
    coms = [frames[i + 1][:3, :3] @ um.LINK_COM[i] + frames[i + 1][:3, 3] for i in range(6)]
    links = list(range(1, 7))
    if extra is not None:                      # (mass, com in flange frame)
        masses.append(extra[0])
        coms.append(frames[6][:3, :3] @ extra[1] + frames[6][:3, 3])
        links.append(6)
    tau = np.zeros(6)
    for m, c, link in zip(masses, coms, links, strict=True):
        f = np.array([0, 0, -m * g])
        for j in range(link):                  # joints 1..link move this mass
            z, o = frames[j][:3, 2], frames[j][:3, 3]
            tau[j] -= np.cross(z, c - o) @ f   # holding torque = -(generalised gravity force)
    return tau


def test_cross_check_values_of_reference():
    # ur10e.md: g(0) = [0, -121.29, -39.30, 0, 0, 0]; at Q_CHECK flange [0.6914, -0.1742,
    # 0.6769] and g = [0, 42.59, 42.59, 3.29, 0, 0]. Printed to 2 (4) decimals.
    np.testing.assert_allclose(ur10e.gravity_torque(np.zeros(6)),
                               [0, -121.29, -39.30, 0, 0, 0], atol=0.005)
    np.testing.assert_allclose(ur10e.forward_kinematics(Q_CHECK)[:3, 3],
                               [0.6914, -0.1742, 0.6769], atol=0.00005)
    # we get 42.5845 for joints 2 and 3 (the reference prints 42.59: within one unit of the
    # last printed digit, 0.013 %); joint 4 3.2859 -> 3.29
    np.testing.assert_allclose(ur10e.gravity_torque(Q_CHECK), [0, 42.59, 42.59, 3.29, 0, 0],
                               atol=0.01)


def test_fk_equals_closed_form_dh_and_ur_analytic_ik():
    ur_ik = pytest.importorskip("ur_analytic_ik")
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, (50, 6)):
        T = ur10e.forward_kinematics(q)
        np.testing.assert_allclose(T, dh_fk(q), atol=1e-12)
        np.testing.assert_allclose(T, ur_ik.ur10e.forward_kinematics(*q), atol=1e-9)


def test_gravity_equals_virtual_work_from_table():
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, (20, 6)):
        np.testing.assert_allclose(ur10e.gravity_torque(q), dh_gravity(q), atol=1e-9)


def test_payload_adds_its_gravity_and_ft_sensor_reads_it():
    m, com = 2.5, np.array([0.01, -0.02, 0.1])
    model = um.load_model(payload_mass=m, payload_com=com)
    robot = RobotModel(model)
    q = np.array([0.4, -1.1, 1.3, -0.9, 1.2, 0.3])
    np.testing.assert_allclose(robot.gravity_torque(q), dh_gravity(q, extra=(m, com)), atol=1e-9)
    # hold the arm with exactly g(q): at rest the sensor carries the payload weight
    d = mujoco.MjData(model)
    d.qpos[:6] = q
    d.ctrl[:] = robot.gravity_torque(q)
    mujoco.mj_forward(model, d)
    assert np.abs(d.qacc).max() < 1e-8
    R = d.site_xmat[model.site(um.FLANGE_SITE).id].reshape(3, 3)
    f_world = R @ d.sensordata[0:3]
    np.testing.assert_allclose(f_world, [0, 0, m * 9.81], atol=1e-9)
    lever = R @ com
    t_world = R @ d.sensordata[3:6]
    np.testing.assert_allclose(t_world, np.cross(lever, [0, 0, -m * 9.81]) * -1, atol=1e-9)


def test_spec_is_extensible_through_the_flange():
    spec = um.build_spec()
    bar = spec.body(um.FLANGE_BODY).add_body(name="bar", pos=[0, 0, 0.05])
    bar.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5, 0.02, 0.02], mass=3.0)
    model = spec.compile()
    q = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
    robot = RobotModel(model)
    bare = ur10e.gravity_torque(q)
    extra = robot.gravity_torque(q) - bare
    assert abs(extra[1]) > 1.0                                   # the bar's weight is felt
    np.testing.assert_allclose(extra, dh_gravity(q, extra=(3.0, np.array([0, 0, 0.05])))
                               - dh_gravity(q), atol=1e-9)


def test_limits_in_model():
    model = um.load_model()
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], um.MAX_TORQUE)
    assert np.all(model.actuator_ctrllimited)
    assert model.jnt_range[2, 1] == pytest.approx(np.pi)
    masses = [model.body(f"{n}_link").mass[0] for n in um.LINK_NAMES]
    np.testing.assert_allclose(masses, um.LINK_MASS)
    assert model.body(um.FLANGE_BODY).mass[0] == 0.0


def test_bad_input_raises():
    with pytest.raises(CocarryError, match="q"):
        ur10e.forward_kinematics([0, 0, 0])
    with pytest.raises(CocarryError, match="non-finite"):
        ur10e.gravity_torque([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(CocarryError, match="payload_mass"):
        um.load_model(payload_mass=-1)
    with pytest.raises(CocarryError, match="pose"):
        ur10e.inverse_kinematics(np.eye(3), np.zeros(6))


def test_robot_model_in_a_larger_scene_with_moved_base():
    # the system area builds one scene: a free-floating body besides the arm, base moved
    spec = um.build_spec()
    human = spec.worldbody.add_body(name="human", pos=[1.5, 0, 1])
    human.add_freejoint()
    human.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], mass=5.0)
    spec.body(um.BASE_BODY).pos = [0.2, 0.1, 0.0]
    spec.body(um.BASE_BODY).quat = [np.cos(0.3), 0, 0, np.sin(0.3)]
    model = spec.compile()
    assert model.nv == 12
    robot = RobotModel(model)
    q = np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2])
    # base-frame quantities are unchanged by where the base stands (gravity: vertical axis turn)
    np.testing.assert_allclose(robot.forward_kinematics(q), ur10e.forward_kinematics(q),
                               atol=1e-12)
    np.testing.assert_allclose(robot.jacobian(q), ur10e.jacobian(q), atol=1e-12)
    np.testing.assert_allclose(robot.gravity_torque(q), ur10e.gravity_torque(q), atol=1e-9)
