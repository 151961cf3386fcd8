"""Joint-space PD with online gravity compensation (thesis §4.2, Fig. 4.6).

``tau = K_p (q_d - q) + K_d (qd_d - qd) + g(q)``, clamped to the joint torque limits, with
``g(q)`` recomputed from the MuJoCo model every cycle (payload / carried object included when
the model has them). Siciliano et al.: with positive-definite gains and exact online gravity the
regulation is globally asymptotically stable.

The thesis gains (:data:`THESIS_KP`, :data:`THESIS_KD`) are the defaults. On the UR10e model
they are soft and under-damped: with the joint inertias of the arm (armature included) the
damping ratios ``K_d / (2 sqrt(K_p M_ii))`` are about 0.05–0.3 (see
``docs/control.md`` and :meth:`JointPD.damping_ratios`); :meth:`JointPD.tuned` gives
critically damped gains for a chosen bandwidth from the mass-matrix diagonal.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from ..robot import ur10e_model as um
from ..robot.kinematics import RobotModel

__all__ = ["THESIS_KD", "THESIS_KP", "JointPD"]

THESIS_KP = np.array([400.0, 400.0, 150.0, 100.0, 80.0, 40.0])
THESIS_KD = np.array([23.125, 23.125, 20.125, 7.625, 4.0625, 0.5])


class JointPD:
    """PD + online gravity compensation.

    Parameters
    ----------
    robot: :class:`RobotModel` used for ``g(q)`` (its private data; default bare UR10e)
    kp, kd: (6,) gains [N m/rad], [N m s/rad] (default: the thesis' gains)
    torque_limit: (6,) symmetric limits [N m] (default UR10e: 330, 330, 150, 56, 56, 56)
    gravity: compensate gravity online (default True)
    coriolis: also compensate c(q, qd) (default False, as in the thesis)
    """

    def __init__(self, robot: RobotModel | None = None, kp=THESIS_KP, kd=THESIS_KD,
                 torque_limit=um.MAX_TORQUE, gravity: bool = True, coriolis: bool = False):
        self.robot = robot if robot is not None else RobotModel()
        self.kp = as_vector(kp, "kp", 6)
        self.kd = as_vector(kd, "kd", 6)
        self.torque_limit = as_vector(torque_limit, "torque_limit", 6)
        if np.any(self.kp <= 0) or np.any(self.kd < 0) or np.any(self.torque_limit <= 0):
            raise CocarryError("JointPD: kp and torque_limit must be > 0, kd >= 0")
        self.gravity = bool(gravity)
        self.coriolis = bool(coriolis)
        self.last_unclamped = np.zeros(6)
        self.saturated = False

    def torque(self, q_des, q, qd, qd_des=None) -> np.ndarray:
        """(6,) joint torque command [N m] (no validation: hot path)."""
        tau = self.kp * (q_des - q)
        if qd_des is None:
            tau -= self.kd * qd
        else:
            tau += self.kd * (qd_des - qd)
        if self.coriolis:
            tau += self.robot.bias_torque(q, qd)
        elif self.gravity:
            tau += self.robot.gravity_torque(q)
        self.last_unclamped = tau
        lim = self.torque_limit
        out = np.minimum(np.maximum(tau, -lim), lim)
        self.saturated = bool(np.any(out != tau))
        return out

    def damping_ratios(self, q) -> np.ndarray:
        """Per-joint damping ratio ``K_d / (2 sqrt(K_p M_ii(q)))`` at configuration ``q``."""
        M = self.robot.mass_matrix(as_vector(q, "q", 6))
        return self.kd / (2.0 * np.sqrt(self.kp * np.diag(M)))

    def natural_frequencies(self, q) -> np.ndarray:
        """Per-joint ``sqrt(K_p / M_ii(q))`` [rad/s]."""
        M = self.robot.mass_matrix(as_vector(q, "q", 6))
        return np.sqrt(self.kp / np.diag(M))

    @classmethod
    def tuned(cls, robot: RobotModel | None = None, q=None, bandwidth_hz: float = 4.0,
              zeta: float = 1.0, **kwargs) -> JointPD:
        """Gains ``K_p = w^2 M_ii``, ``K_d = 2 zeta w M_ii`` from the mass matrix at ``q``
        (default: the home pose). Keep ``2 zeta w dt`` well below 2 at 500 Hz."""
        robot = robot if robot is not None else RobotModel()
        w = 2 * np.pi * positive(bandwidth_hz, "bandwidth_hz")
        q = np.array([0.0, -np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, 0.0]) if q is None \
            else as_vector(q, "q", 6)
        Mii = np.diag(robot.mass_matrix(q))
        return cls(robot, kp=w * w * Mii, kd=2 * positive(zeta, "zeta") * w * Mii, **kwargs)
