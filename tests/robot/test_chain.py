"""The compiled serial chain used by the IK equals MuJoCo's own kinematics of the model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cocarry.core.ik import _fk, _jacobian
from cocarry.errors import CocarryError
from cocarry.robot import ur10e_model as um
from cocarry.robot._chain import chain_from_model
from cocarry.robot.kinematics import RobotModel
from cocarry.system.scene import SceneSpec, build_scene


def _models():
    yield "bare flange", um.load_model(), um.FLANGE_SITE
    yield "tcp offset + payload", um.load_model(um.ModelOptions(
        tcp_offset=np.array([0.01, -0.02, 0.15]), payload_mass=2.0)), um.TCP_SITE
    yield "co-carrying scene", build_scene(SceneSpec()), um.TCP_SITE


@pytest.mark.parametrize("name,model,site", list(_models()), ids=lambda x: x
                         if isinstance(x, str) else "")
def test_chain_pose_and_jacobian_equal_mujoco(name, model, site):
    robot = RobotModel(model, site=site)
    c = robot.chain
    rng = np.random.default_rng(5)
    zw, pw = np.empty((6, 3)), np.empty((6, 3))
    R, p, J = np.empty((3, 3)), np.empty(3), np.empty((6, 6))
    for q in rng.uniform(-np.pi, np.pi, (50, 6)):
        _fk(q, c.array, zw, pw, R, p)
        _jacobian(zw, pw, p, J)
        p_ref, R_ref = robot.site_pose(q)
        assert np.max(np.abs(p - p_ref)) < 1e-12
        assert np.max(np.abs(R - R_ref)) < 1e-12
        assert np.max(np.abs(J - robot.jacobian(q))) < 1e-12


def test_chain_rejects_a_site_behind_another_joint():
    # a site on a body with its own (slide) joint after the flange cannot be a rigid IK target
    ms = um.build_spec(um.ModelOptions())
    b = ms.body(um.FLANGE_BODY).add_body(name="slider")
    b.add_joint(name="slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=0.1)
    b.add_site(name="tip")
    model = ms.compile()
    ids = [model.joint(n).id for n in um.JOINT_NAMES]
    with pytest.raises(CocarryError, match="own joint"):
        chain_from_model(model, model.body(um.BASE_BODY).id, ids, model.site("tip").id)


def _solver_and_pose(**kw):
    from cocarry.robot.kinematics import IKSolver

    ik = IKSolver(RobotModel(), **kw)
    q0 = np.array([0.3, -1.2, 1.4, -1.5, -1.5, 0.2])
    p, R = ik.robot.site_pose(q0)
    return ik, q0, p, R


def test_ik_step_is_scaled_to_max_step_and_manipulability_is_at_the_seed():
    ik, q0, p, R = _solver_and_pose(max_step=0.01)
    res = ik.solve(p + [0.2, -0.1, 0.1], R, q0, max_iterations=1)
    dq = res.q - q0
    assert res.iterations == 1 and not res.success
    assert np.max(np.abs(dq)) == pytest.approx(0.01, rel=1e-12)      # scaled, not clipped
    # the whole step is scaled (direction kept): compare with an unlimited single step
    free, _, _, _ = _solver_and_pose(max_step=10.0)
    dq_free = free.solve(p + [0.2, -0.1, 0.1], R, q0, max_iterations=1).q - q0
    assert np.allclose(dq, dq_free * 0.01 / np.max(np.abs(dq_free)), atol=1e-12)
    assert ik.last_manipulability == pytest.approx(ik.robot.manipulability(q0), rel=1e-9)


def test_ik_joint_limits_and_total_step_bound_hold():
    ik, q0, p, R = _solver_and_pose()
    bound = np.full(6, 0.004)
    res = ik.solve(p + [0.05, 0.05, -0.05], R, q0, max_iterations=10, max_joint_step=bound)
    assert np.all(np.abs(res.q - q0) <= bound + 1e-15)


@pytest.mark.parametrize("bad", ["position", "quat"])
def test_ik_non_finite_target_fails_and_keeps_the_seed(bad):
    ik, q0, p, R = _solver_and_pose()
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    if bad == "position":
        p = p.copy()
        p[1] = np.nan
    else:
        quat = np.array([np.nan, 0.0, 0.0, 1.0])
    res = ik.solve(p, None, q0, quat=quat)
    assert not res.success and np.array_equal(res.q, q0)


def test_ik_accepts_read_only_and_integer_inputs():
    ik, q0, p, R = _solver_and_pose()
    p_ro, R_ro = p.copy(), R.copy()
    p_ro.flags.writeable = False
    R_ro.flags.writeable = False
    a = ik.solve(p_ro, R_ro, q0, max_iterations=np.int64(3), tol_position=0, tol_orientation=0)
    b = ik.solve(p, R, q0, max_iterations=3, tol_position=0.0, tol_orientation=0.0)
    assert np.array_equal(a.q, b.q)
