"""One 2 ms control cycle: admittance + tank + limits -> IK -> joint PD + gravity.

:class:`ControlStack` is what the simulation backend runs behind ``command_pose`` (and what
``benchmarks/bench_control.py`` times). The IK runs a few warm-started damped-least-squares
iterations per cycle with the joint step bounded by the UR10e speed limits, the manipulability of
the IK solution feeds the singularity damping of the safety limits, and the PD computes the
torque with online gravity compensation.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_vector, positive
from ..robot import ur10e_model as um
from ..robot.kinematics import IKSolver, RobotModel
from ._math import mat_to_quat, quat_to_mat
from .admittance import AdmittanceController
from .pd import JointPD
from .safety import SafetyLimits

__all__ = ["ControlStack"]


class ControlStack:
    """Admittance (+ energy tank, safety limits) -> IK -> PD + gravity, one call per cycle.

    Parameters
    ----------
    admittance: the :class:`AdmittanceController` (if its ``limits`` is None, default
        :class:`SafetyLimits` are installed)
    model: compiled MuJoCo model used for IK and gravity (default: bare UR10e); include the
        payload/carried object so gravity compensation is exact
    pd: a :class:`JointPD` (default: thesis gains on ``model``)
    ik_iterations: DLS iterations per cycle (warm start from the previous solution)
    site: IK target site (default TCP)
    """

    def __init__(self, admittance: AdmittanceController, model=None, pd: JointPD | None = None,
                 ik_iterations: int = 3, site: str = um.TCP_SITE,
                 max_joint_speed=um.MAX_JOINT_SPEED):
        self.admittance = admittance
        if admittance.limits is None:
            admittance.limits = SafetyLimits()
        model = model if model is not None else um.load_model()
        self.ik_robot = RobotModel(model, site=site)
        self.ik = IKSolver(self.ik_robot)
        self.pd = pd if pd is not None else JointPD(RobotModel(model))
        self.ik_iterations = int(ik_iterations)
        self.max_joint_speed = as_vector(max_joint_speed, "max_joint_speed", 6)
        self._step_max = self.max_joint_speed * admittance.dt
        positive(self.ik_iterations, "ik_iterations")
        self.q_ik = None
        self.ik_ok = True
        self.n_ik_fail = 0

    def reset(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Start at joint angles ``q``: the compliant frame is put at the TCP pose there.

        Returns that TCP pose (position, quaternion) — use it as the initial desired pose.
        """
        q = as_vector(q, "q", 6)
        self.q_ik = q.copy()
        p, R = self.ik_robot.site_pose(q)
        quat = mat_to_quat(R)
        self.admittance.reset(position=p, quat=quat, desired_position=p, desired_quat=quat)
        self.n_ik_fail = 0
        return p, quat

    def step(self, force, torque, p_d, q_d, q, qd) -> np.ndarray:
        """One cycle: wrench (base frame) and desired TCP pose in, joint torques (6,) out."""
        if self.q_ik is None:
            self.reset(q)
        adm = self.admittance
        adm.limits.manipulability = self.ik_robot.manipulability(self.q_ik)
        p_c, q_c = adm.step(force, torque, p_d, q_d)
        res = self.ik.solve(p_c, quat_to_mat(q_c), self.q_ik, max_iterations=self.ik_iterations,
                            max_joint_step=self._step_max)
        if not res.success:
            self.n_ik_fail += 1
        self.ik_ok = res.success
        self.q_ik = res.q
        return self.pd.torque(res.q, q, qd)
