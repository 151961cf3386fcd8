"""Joint PD with online gravity compensation on the MuJoCo plant."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.control.pd import JointPD
from cocarry.errors import CocarryError
from cocarry.robot import ur10e
from cocarry.robot import ur10e_model as um
from cocarry.robot.kinematics import RobotModel
from cocarry.robot.plant import Plant


def _random_poses(n, seed=7):
    rng = np.random.default_rng(seed)
    return ur10e.HOME + rng.uniform(-1.0, 1.0, (n, 6)) * [2.5, 0.9, 1.2, 1.5, 1.5, 3.0]


def test_zero_error_drift_below_1mm_in_10s_in_20_poses():
    model = um.load_model(payload_mass=2.0, payload_com=[0, 0, 0.08])   # with a tool
    plant = Plant(model)
    pd = JointPD(RobotModel(model))
    worst = 0.0
    for q0 in _random_poses(20):
        plant.reset(q0)
        p0, _ = plant.site_pose()
        for _ in range(5000):                                   # 10 s at 500 Hz
            plant.step(pd.torque(q0, plant.q, plant.qd))
        worst = max(worst, float(np.linalg.norm(plant.site_pose()[0] - p0)))
    assert worst < 1e-3
    # the test can fail: compensating the bare arm's gravity (payload ignored) sags
    plant.reset(_random_poses(1)[0])
    p0, _ = plant.site_pose()
    bare = JointPD(RobotModel(um.load_model()), kp=np.full(6, 1e-3), kd=np.full(6, 1e-3))
    for _ in range(1000):
        plant.step(bare.torque(_random_poses(1)[0], plant.q, plant.qd))
    assert np.linalg.norm(plant.site_pose()[0] - p0) > 1e-2


@pytest.mark.parametrize("joint_step", [0.1, -0.2])
def test_thesis_gains_converge_to_step_targets_within_torque_limits(joint_step):
    plant = Plant()
    pd = JointPD()
    # issue 5 / thesis ch. 4, written out here (not the code's own constants)
    np.testing.assert_array_equal(pd.kp, [400.0, 400.0, 150.0, 100.0, 80.0, 40.0])
    np.testing.assert_array_equal(pd.kd, [23.125, 23.125, 20.125, 7.625, 4.0625, 0.5])
    q_target = ur10e.HOME + joint_step
    plant.reset(ur10e.HOME)
    peak = np.zeros(6)
    err = []
    for _ in range(6000):                                        # 12 s
        tau = pd.torque(q_target, plant.q, plant.qd)
        peak = np.maximum(peak, np.abs(pd.last_unclamped))
        plant.step(tau)
        err.append(np.abs(plant.q - q_target).max())
    assert np.all(peak <= um.MAX_TORQUE)                        # never needed saturation
    assert err[-1] < 1e-4
    assert max(err[-500:]) < 1e-3


def test_thesis_gains_are_underdamped_on_the_ur10e_and_tuned_gains_are_not():
    pd = JointPD()
    z = pd.damping_ratios(ur10e.HOME)
    assert np.all(z < 0.7) and z[5] < 0.1                        # wrist 3: zeta ~ 0.07
    tuned = JointPD.tuned(bandwidth_hz=4.0)
    np.testing.assert_allclose(tuned.damping_ratios(ur10e.HOME), 1.0, rtol=1e-9)
    # the tuned PD settles a 0.1 rad step faster (smaller residual after 2.5 s)
    results = []
    for ctl in (pd, tuned):
        plant = Plant()
        plant.reset(ur10e.HOME)
        target = ur10e.HOME + 0.1
        e = []
        for _ in range(1500):
            plant.step(ctl.torque(target, plant.q, plant.qd))
            e.append(plant.q - target)
        e = np.array(e)
        results.append(np.abs(e[-250:]).max())
    assert results[1] < results[0]


def test_pd_bad_gains_raise():
    with pytest.raises(CocarryError):
        JointPD(kp=-np.ones(6))
    with pytest.raises(CocarryError):
        JointPD(kd=np.ones(5))
