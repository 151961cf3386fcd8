"""Public UR10e functions on the project's own MuJoCo model (bare arm, no payload).

>>> from cocarry.robot import ur10e
>>> T = ur10e.forward_kinematics([0, -1.5708, -1.5708, -1.5708, 1.5708, 0])   # flange in base
>>> tau = ur10e.gravity_torque([0, 0, 0, 0, 0, 0])                            # [N m]
>>> q = ur10e.inverse_kinematics(T, q_seed=[0, -1.5, -1.5, -1.5, 1.5, 0])

Frames: ``base`` is DH frame 0 (the UR controller's base frame), the flange is DH frame 6.
For a model with payload or a carried object build a :class:`~cocarry.robot.kinematics.RobotModel`
from :func:`~cocarry.robot.ur10e_model.load_model` / ``build_spec``.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from . import ur10e_model as model_builder
from .kinematics import IKSolver, RobotModel, check_pose

__all__ = [
    "HOME",
    "MAX_JOINT_SPEED",
    "MAX_TORQUE",
    "REACH",
    "default_robot",
    "forward_kinematics",
    "gravity_torque",
    "inverse_kinematics",
    "jacobian",
]

MAX_TORQUE = model_builder.MAX_TORQUE
MAX_JOINT_SPEED = model_builder.MAX_JOINT_SPEED
REACH = 1.3
MAX_IK_TOL = 1e-2
"""Loosest accepted :func:`inverse_kinematics` tolerance [m and rad]."""
"""Nominal reach [m] (shoulder to flange)."""
HOME = np.array([0.0, -np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, 0.0])
"""A well-conditioned joint configuration [rad] (the cross-check pose of ur10e.md)."""

# Fixed seeds tried (after the caller's) when the DLS iteration fails: shoulder left/right,
# elbow up/down, wrist flipped. Restarting is cheaper and more reliable than a smarter step.
_RESTART_SEEDS = np.array([
    [0.0, -1.57, -1.57, -1.57, 1.57, 0.0],
    [0.0, -1.0, 1.5, -2.0, -1.57, 0.0],
    [3.14, -2.1, 1.57, -1.0, 1.57, 0.0],
    [0.0, -2.1, -1.57, 0.5, -1.57, 0.0],
    [1.57, -1.2, 1.8, -0.6, 1.57, 0.0],
    [-1.57, -1.2, -1.8, -1.9, -1.57, 0.0],
    [0.0, -0.5, -2.0, 1.0, 1.57, 0.0],
    [3.14, -1.0, -1.57, -2.0, -1.57, 0.0],
])

_ROBOT: RobotModel | None = None
_IK: IKSolver | None = None


def default_robot() -> RobotModel:
    """The shared bare-arm :class:`RobotModel` used by the functions of this module."""
    global _ROBOT, _IK
    if _ROBOT is None:
        _ROBOT = RobotModel()
        _IK = IKSolver(_ROBOT, tol_position=1e-9, tol_orientation=1e-9, damping="error",
                       lambda_min=1e-6)
    return _ROBOT


def forward_kinematics(q) -> np.ndarray:
    """(4, 4) flange pose (DH frame 6) in the base frame for joint angles ``q`` (6,) [rad]."""
    return default_robot().forward_kinematics(as_vector(q, "q", 6))


def jacobian(q) -> np.ndarray:
    """(6, 6) geometric flange Jacobian [v; omega] in base-frame axes."""
    return default_robot().jacobian(as_vector(q, "q", 6)).copy()


def gravity_torque(q) -> np.ndarray:
    """(6,) holding torque g(q) [N m] of ``tau = M(q) qdd + C(q, qd) qd + g(q)`` (g = 9.81)."""
    return default_robot().gravity_torque(as_vector(q, "q", 6))


def inverse_kinematics(pose, q_seed, *, tol: float = 1e-9, max_iterations: int = 200) -> np.ndarray:
    """Joint angles (6,) placing the flange at ``pose`` ((4, 4), base frame).

    Damped least squares from ``q_seed`` (the solution nearest the seed's basin is returned);
    when that fails, a fixed set of other seeds is tried. Joint limits are respected.
    ``tol`` (m and rad, in ``(0, 1e-2]``) is the accepted residual; ``max_iterations`` (>= 1)
    the DLS budget per seed.

    Raises
    ------
    ValueError (:class:`~cocarry.errors.CocarryError`) for a malformed pose/seed, or when no
    solution within ``tol`` (m and rad) is found (pose unreachable).
    """
    p, R = check_pose(pose)
    seed = as_vector(q_seed, "q_seed", 6)
    tol = positive(tol, "tol")
    if tol > MAX_IK_TOL:
        raise CocarryError(f"tol: must be <= {MAX_IK_TOL:g} (m and rad), got {tol!r}; a looser "
                           "tolerance would report poses far from the target as solved")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) \
            or max_iterations < 1:
        raise CocarryError(f"max_iterations: must be an integer >= 1, got {max_iterations!r}")
    default_robot()
    assert _IK is not None
    # cheap reachability pre-check: the wrist centre must lie within the arm's reach
    wrist = p - R[:, 2] * model_builder.DH_D[5]
    shoulder = np.array([0.0, 0.0, model_builder.DH_D[0]])
    arm = abs(model_builder.DH_A[1]) + abs(model_builder.DH_A[2])
    if np.linalg.norm(wrist - shoulder) > arm + model_builder.DH_D[3] + 1e-6:
        raise CocarryError(f"pose: position {np.round(p, 4).tolist()} is out of reach")
    best = None
    for s in (seed, *_RESTART_SEEDS):
        res = _IK.solve(p, R, s, max_iterations=int(max_iterations), tol_position=tol,
                        tol_orientation=tol)
        if res.success:
            return res.q.copy()
        if best is None or res.position_error + res.orientation_error < best:
            best = res.position_error + res.orientation_error
    raise CocarryError(
        f"pose: no inverse-kinematics solution found (best residual {best:.3g}); unreachable")
