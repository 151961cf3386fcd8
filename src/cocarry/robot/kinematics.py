"""Kinematics and dynamics of a compiled UR10e model on a private :class:`mujoco.MjData`.

:class:`RobotModel` wraps a compiled model (bare or extended with payload / carried object) and
computes, with MuJoCo's C functions only (``mj_kinematics``, ``mj_comPos``, ``mj_jacSite``,
``mj_rne``), the site pose, geometric Jacobian, gravity torque and manipulability. Its private
``MjData`` never touches the simulation's data, so it is safe to call from the 500 Hz loop.

:class:`IKSolver` is a damped-least-squares (Levenberg–Marquardt) inverse kinematics on that
Jacobian, with joint limits, joint-step limits, warm start and manipulability-dependent damping
(Nakamura's singularity-robust inverse), so joint speeds stay bounded near singular poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .._validation import as_array, as_vector, positive
from ..core.ik import ik_solve
from ..errors import CocarryError
from . import ur10e_model as um
from ._chain import chain_from_model

__all__ = ["IKResult", "IKSolver", "RobotModel", "pose_error"]


class RobotModel:
    """Kinematics/dynamics queries on a compiled model (private ``MjData``).

    Parameters
    ----------
    model:
        A compiled :class:`mujoco.MjModel` containing the UR10e joints (default: the bare model).
    site:
        Site whose pose is "the end effector" (default the flange site).
    """

    def __init__(self, model: mujoco.MjModel | None = None, site: str = um.FLANGE_SITE):
        self.model = model if model is not None else um.load_model()
        self.data = mujoco.MjData(self.model)
        try:
            self.site_id = self.model.site(site).id
        except KeyError:
            raise CocarryError(f"site: model has no site named {site!r}") from None
        self.qadr = np.array([self.model.joint(n).qposadr[0] for n in um.JOINT_NAMES])
        self.dadr = np.array([self.model.joint(n).dofadr[0] for n in um.JOINT_NAMES])
        self._contiguous = bool(np.all(self.qadr == np.arange(6)) and
                                np.all(self.dadr == np.arange(6)))
        base = self.model.body(um.BASE_BODY).id
        self._base_id = base
        rng = np.array([self.model.joint(n).range for n in um.JOINT_NAMES])
        self.q_min, self.q_max = rng[:, 0].copy(), rng[:, 1].copy()
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._jac = np.zeros((6, 6))
        self._rne = np.zeros(self.model.nv)
        self._q_key = b""
        self._chain = None                # built on first use by the compiled IK
        self._nv6 = self._contiguous and self.model.nv == 6
        # the base is a fixed body: its world pose is constant
        mujoco.mj_kinematics(self.model, self.data)
        self._base_p = self.data.xpos[base].copy()
        self._base_R = self.data.xmat[base].reshape(3, 3).copy()
        self._base_world = bool(np.allclose(self._base_p, 0) and
                                np.allclose(self._base_R, np.eye(3)))

    # -- state --------------------------------------------------------------------------------
    def _set_q(self, q) -> None:
        """Set the joint angles and run forward kinematics (skipped when unchanged)."""
        key = q.tobytes()
        if key == self._q_key:
            return
        d = self.data
        if self._contiguous:
            d.qpos[:6] = q
        else:
            d.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        self._q_key = key

    @property
    def chain(self):
        """The model's base -> site serial chain as constant arrays (for the compiled IK)."""
        if self._chain is None:
            self._chain = chain_from_model(
                self.model, self._base_id, [self.model.joint(n).id for n in um.JOINT_NAMES],
                self.site_id)
        return self._chain

    def _base_relative(self, pos, mat):
        """Convert a world-frame position/rotation to the robot base frame."""
        return self._base_R.T @ (pos - self._base_p), self._base_R.T @ mat

    # -- public queries -----------------------------------------------------------------------
    def site_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation matrix (3, 3) of the site in the base frame."""
        self._set_q(q)
        pos = self.data.site_xpos[self.site_id]
        mat = self.data.site_xmat[self.site_id].reshape(3, 3)
        if not self._base_world:
            return self._base_relative(pos, mat)
        return pos.copy(), mat.copy()

    def forward_kinematics(self, q) -> np.ndarray:
        """(4, 4) homogeneous pose of the site in the base frame."""
        q = as_vector(q, "q", 6)
        p, R = self.site_pose(q)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = p
        return T

    def jacobian(self, q) -> np.ndarray:
        """(6, 6) geometric Jacobian [linear; angular] of the site, base-frame axes."""
        self._set_q(q)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site_id)
        J = self._jac
        if self._nv6:
            J[:3] = self._jacp
            J[3:] = self._jacr
        else:
            J[:3] = self._jacp[:, self.dadr]
            J[3:] = self._jacr[:, self.dadr]
        if not self._base_world:
            J[:3] = self._base_R.T @ J[:3]
            J[3:] = self._base_R.T @ J[3:]
        return J

    def gravity_torque(self, q) -> np.ndarray:
        """(6,) holding torque g(q) [N m] of the whole model (payload/attachments included)."""
        self._set_q(q)
        d = self.data
        d.qvel[:] = 0.0
        mujoco.mj_rne(self.model, d, 0, self._rne)
        if self._nv6:
            return self._rne.copy()
        return self._rne[self.dadr]

    def bias_torque(self, q, qd) -> np.ndarray:
        """(6,) c(q, qd) + g(q): Coriolis, centrifugal and gravity torque [N m]."""
        self._set_q(q)
        d = self.data
        if self._contiguous:
            d.qvel[:6] = qd
        else:
            d.qvel[self.dadr] = qd
        mujoco.mj_comVel(self.model, d)
        mujoco.mj_rne(self.model, d, 0, self._rne)
        d.qvel[:] = 0.0
        return self._rne[self.dadr].copy()

    def mass_matrix(self, q) -> np.ndarray:
        """(6, 6) joint-space inertia M(q) (armature included) [kg m^2]."""
        self._set_q(q)
        mujoco.mj_crb(self.model, self.data)
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[np.ix_(self.dadr, self.dadr)]

    def manipulability(self, q) -> float:
        """Yoshikawa's measure sqrt(det(J J^T)) of the site Jacobian (0 at a singularity)."""
        return _manipulability(self.jacobian(q))


def _manipulability(J) -> float:
    """sqrt(det(J J^T)) via a Cholesky factor (MuJoCo C), 0 when rank deficient."""
    L = J @ J.T
    if mujoco.mju_cholFactor(L, 0.0) < L.shape[0]:
        return 0.0
    return float(np.prod(np.diagonal(L)))


def pose_error(p_target, R_target, p, R) -> np.ndarray:
    """(6,) pose error [p_target - p; rotation vector of R_target R^T] in the base frame."""
    e = np.empty(6)
    e[:3] = p_target - p
    e[3:] = _rotvec(R_target @ R.T)
    return e


def _rotvec(R) -> np.ndarray:
    """Rotation vector of a rotation matrix (the project's quaternion helpers)."""
    # lazy import: cocarry.control imports cocarry.robot
    from ..control._math import mat_to_quat, quat_to_rotvec

    return quat_to_rotvec(mat_to_quat(R))


@dataclass
class IKResult:
    """Outcome of :meth:`IKSolver.solve`."""

    q: np.ndarray
    success: bool
    iterations: int
    position_error: float      # [m]
    orientation_error: float   # [rad]
    damping: float             # last DLS damping lambda


class IKSolver:
    """Damped-least-squares IK on a :class:`RobotModel`'s site Jacobian.

    Each iteration solves ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the 6-D pose error ``e``
    (position, rotation vector), clamps every joint step to ``max_step`` and the result to the
    joint limits. ``lambda`` grows as the manipulability ``w`` drops below ``w_threshold``
    (``lambda^2 = lambda_max^2 (1 - w/w_threshold)^2``, Nakamura & Hanafusa), so the joint steps
    stay bounded near singularities at the price of a small tracking error there.

    Parameters
    ----------
    robot: the :class:`RobotModel` (its site is the IK target frame)
    tol_position, tol_orientation: convergence tolerances [m], [rad]
    lambda_min, lambda_max: DLS damping range
    w_threshold: manipulability below which damping rises
    max_step: per-iteration joint step limit [rad]
    damping: ``"manipulability"`` (above; for the control loop, bounded joint speeds) or
        ``"error"`` (Sugihara's Levenberg–Marquardt ``lambda^2 = |e|^2 / 2 + lambda_min^2``, which
        converges to full precision even at singular targets; for offline solves)
    """

    def __init__(self, robot: RobotModel | None = None, *, tol_position: float = 1e-7,
                 tol_orientation: float = 1e-7, lambda_min: float = 1e-4,
                 lambda_max: float = 0.05, w_threshold: float = 0.01, max_step: float = 0.5,
                 damping: str = "manipulability"):
        if damping not in ("manipulability", "error"):
            raise CocarryError(f"damping: expected 'manipulability' or 'error', got {damping!r}")
        self.damping = damping
        self.robot = robot if robot is not None else RobotModel()
        self.tol_position = positive(tol_position, "tol_position")
        self.tol_orientation = positive(tol_orientation, "tol_orientation")
        self.lambda_min = positive(lambda_min, "lambda_min", allow_zero=True)
        self.lambda_max = positive(lambda_max, "lambda_max")
        self.w_threshold = positive(w_threshold, "w_threshold")
        self.max_step = positive(max_step, "max_step")

    def solve(self, position, rotation, q_seed, max_iterations: int = 100,
              max_joint_step: np.ndarray | float | None = None, *, quat=None,
              tol_position: float | None = None,
              tol_orientation: float | None = None) -> IKResult:
        """Iterate from ``q_seed`` towards the site pose (``position`` (3,), ``rotation`` (3, 3)
        or, with ``rotation=None``, the unit quaternion ``quat`` [w, x, y, z]).

        ``tol_position`` / ``tol_orientation`` override the solver's tolerances for this call
        only (the solver is not modified, so a shared solver stays consistent).

        ``max_joint_step`` bounds the *total* change from ``q_seed`` per joint (use
        ``qd_max * dt`` in a control loop). No input validation here (hot path); see
        :func:`cocarry.robot.ur10e.inverse_kinematics` for the checked entry point; a
        non-finite target returns ``success=False`` with ``q`` at the seed. The manipulability
        is left in ``self.last_manipulability``: at the seed in ``"manipulability"`` damping
        mode when it iterates, at the result otherwise.
        """
        robot = self.robot
        q = np.array(q_seed, dtype=float)
        if max_joint_step is not None:
            lo = np.maximum(robot.q_min, q - max_joint_step)
            hi = np.minimum(robot.q_max, q + max_joint_step)
        else:
            lo, hi = robot.q_min, robot.q_max
        if rotation is None:
            qt = np.asarray(quat, dtype=float)
        else:
            qt = np.empty(4)
            mujoco.mju_mat2Quat(qt, np.ascontiguousarray(rotation, dtype=float).reshape(9))
        tp = self.tol_position if tol_position is None else tol_position
        to = self.tol_orientation if tol_orientation is None else tol_orientation
        c = robot.chain
        # the whole Newton loop in one compiled call (see _chain.py for why)
        # private float64 C arrays and Python floats: one compiled specialisation for every
        # caller (a read-only or strided input would otherwise compile a new one, ~1 s)
        copy = np.array
        it, ep2, eo2, lam, w = ik_solve(
            q, copy(position, dtype=float), copy(qt, dtype=float), copy(lo, dtype=float),
            copy(hi, dtype=float), c.array, float(tp * tp), float(to * to), int(max_iterations),
            self.damping == "error", float(self.lambda_min), float(self.lambda_max),
            float(self.w_threshold), float(self.max_step))
        self.last_manipulability = w
        ok = ep2 <= tp * tp and eo2 <= to * to
        return IKResult(q, ok, it, math.sqrt(ep2), math.sqrt(eo2), lam)


def check_pose(pose) -> tuple[np.ndarray, np.ndarray]:
    """Validate a (4, 4) homogeneous pose; return position and rotation matrix."""
    T = as_array(pose, "pose", shape=(4, 4))
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise CocarryError("pose: rotation block is not a proper rotation matrix")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise CocarryError("pose: last row must be [0, 0, 0, 1]")
    return T[:3, 3].copy(), R.copy()
