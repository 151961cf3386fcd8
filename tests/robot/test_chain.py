"""The compiled serial chain used by the IK equals MuJoCo's own kinematics of the model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.robot import ur10e_model as um
from cocarry.robot._chain import _fk, _jacobian, chain_from_model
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
        _fk(q, c.pre_R, c.pre_p, c.axis, c.anchor, c.q0, c.site_R, c.site_p, zw, pw, R, p)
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
