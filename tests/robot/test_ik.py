"""Inverse kinematics: round trips, analytic comparison, unreachable poses, singularities."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.robot import ur10e
from cocarry.robot import ur10e_model as um
from cocarry.robot.kinematics import IKSolver, RobotModel


def _random_q(rng, n):
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    return q


def test_round_trip_from_random_seeds_99_percent():
    rng = np.random.default_rng(42)
    n, ok = 200, 0
    for q in _random_q(rng, n):
        T = ur10e.forward_kinematics(q)
        try:
            qs = ur10e.inverse_kinematics(T, rng.uniform(-np.pi, np.pi, 6))
        except CocarryError:
            continue
        ok += bool(np.allclose(ur10e.forward_kinematics(qs), T, atol=1e-8))
        assert np.all(qs >= um.JOINT_RANGE[:, 0]) and np.all(qs <= um.JOINT_RANGE[:, 1])
    assert ok / n >= 0.99


def test_warm_start_returns_the_nearby_analytic_branch():
    ur_ik = pytest.importorskip("ur_analytic_ik")
    rng = np.random.default_rng(3)
    for q in _random_q(rng, 40):
        T = ur10e.forward_kinematics(q)
        qs = ur10e.inverse_kinematics(T, q + rng.normal(0, 0.05, 6))
        sols = ur_ik.ur10e.inverse_kinematics(T)
        # DLS from a nearby seed lands on the analytic solution of the seed's branch
        wrapped = [np.abs(np.angle(np.exp(1j * (np.asarray(s) - qs)))).max() for s in sols]
        assert min(wrapped) < 1e-6
        np.testing.assert_allclose(np.angle(np.exp(1j * (qs - q))), 0, atol=1e-6)


def test_unreachable_raises_value_error():
    T = np.eye(4)
    T[:3, 3] = [1.6, 0.0, 0.3]
    with pytest.raises(ValueError, match="reach"):
        ur10e.inverse_kinematics(T, ur10e.HOME)
    # inside the reach sphere but with the flange inside the base column: not solvable
    T[:3, 3] = [0.0, 0.0, 0.1807]
    with pytest.raises(ValueError):
        ur10e.inverse_kinematics(T, ur10e.HOME)


def test_joint_steps_bounded_when_driven_through_wrist_singularity():
    # target path sweeping through q5 = 0 (wrist singularity): the manipulability-damped
    # solver with a per-cycle joint-step limit keeps joint speeds within the UR limits
    robot = RobotModel()
    ik = IKSolver(robot)
    dt = 0.002
    q = np.array([0.0, -1.4, 1.6, -1.8, 0.3, 0.0])
    qa = q.copy()
    qb = np.array([0.0, -1.4, 1.6, -1.8, -0.3, 0.0])
    speeds = []
    for s in np.linspace(0, 1, 1500):
        target = robot.forward_kinematics((1 - s) * qa + s * qb)
        new = ik.solve(target[:3, 3], target[:3, :3], q, max_iterations=3,
                       max_joint_step=um.MAX_JOINT_SPEED * dt).q
        speeds.append(np.abs(new - q) / dt)
        q = new
    speeds = np.array(speeds)
    assert np.all(speeds <= um.MAX_JOINT_SPEED + 1e-9)
    # and it still tracks: ends at the final pose
    np.testing.assert_allclose(robot.forward_kinematics(q)[:3, 3],
                               robot.forward_kinematics(qb)[:3, 3], atol=1e-3)


def test_inverse_kinematics_validates_tol_and_iterations():
    T = ur10e.forward_kinematics(ur10e.HOME + 0.3)
    # tol=10 used to "succeed" at the seed, 0.3 m from the target, with no error
    for bad in (10.0, 0.05, 0.0, -1e-9, float("nan"), float("inf"), "x"):
        with pytest.raises(CocarryError, match="tol"):
            ur10e.inverse_kinematics(T, ur10e.HOME, tol=bad)
    for bad in (0, -3, 2.5, float("nan"), True):
        with pytest.raises(CocarryError, match="max_iterations"):
            ur10e.inverse_kinematics(T, ur10e.HOME, max_iterations=bad)


def test_inverse_kinematics_tol_is_per_call_and_honoured():
    T = ur10e.forward_kinematics(ur10e.HOME + 0.3)
    ur10e.default_robot()
    solver = ur10e._IK
    before = (solver.tol_position, solver.tol_orientation)
    q = ur10e.inverse_kinematics(T, ur10e.HOME, tol=1e-3)
    assert (solver.tol_position, solver.tol_orientation) == before     # shared state untouched
    Tq = ur10e.forward_kinematics(q)
    assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= 1e-3
    q = ur10e.inverse_kinematics(T, ur10e.HOME)                        # default 1e-9 still
    assert np.abs(ur10e.forward_kinematics(q) - T).max() < 1e-8
    # one iteration is a legal budget: the seed's own pose is solved in zero steps
    q0 = ur10e.inverse_kinematics(ur10e.forward_kinematics(ur10e.HOME), ur10e.HOME,
                                  max_iterations=1)
    np.testing.assert_allclose(q0, ur10e.HOME, atol=1e-9)
