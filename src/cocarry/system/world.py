"""The simulated human acting on the co-carrying scene (the ``world_hook`` of the sim backend).

Once per control period :class:`HumanCoupling` reads the hand's position and velocity from MuJoCo,
asks the :class:`cocarry.human.HumanArm` for its force and writes it to the hand body's
``xfrc_applied`` (see :mod:`cocarry.system.scene` for why the arm's ``− M_h ẍ`` term is the hand's
point mass and not part of the applied force). After the physics step, :meth:`interaction_force`
reads the force the human applies to the object from the hand's force sensor.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import GRAVITY
from .scene import HAND_BODY, HAND_FORCE_SENSOR, HAND_SITE

__all__ = ["HumanCoupling"]


class HumanCoupling:
    """Couples a :class:`~cocarry.human.HumanArm` to the hand body of the scene.

    Parameters
    ----------
    model:
        The compiled scene.
    human:
        Object with ``force(t, x, v, a) -> (3,)`` (the force on the object for hand position,
        velocity and acceleration) and ``parameters(t) -> {'mass': (3, 3), ...}``.
    """

    def __init__(self, model: mujoco.MjModel, human):
        self.model = model
        self.human = human
        self.body = model.body(HAND_BODY).id
        self.site = model.site(HAND_SITE).id
        self._sadr = model.sensor(HAND_FORCE_SENSOR).adr[0]
        self._vel6 = np.zeros(6)
        self._v_prev = None
        self._a = np.zeros(3)
        self._t_prev = None
        self._mass_t = None
        self._m_body = float(model.body_mass[self.body])
        self.muscle_force = np.zeros(3)
        self.last_x = np.zeros(3)
        self.last_params = (np.zeros(3), np.zeros(3), np.zeros(3))

    def reset(self) -> None:
        """Forget the finite-difference state (call at the start of a run)."""
        self._v_prev = None
        self._t_prev = None
        self._a[:] = 0.0
        self.muscle_force[:] = 0.0
        if hasattr(self.human, "reset"):
            self.human.reset()

    def hand_state(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Hand position and linear velocity (3,) each, base (= world) frame."""
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self.site,
                                 self._vel6, 0)
        return data.site_xpos[self.site].copy(), self._vel6[3:].copy()

    def __call__(self, model, data, t: float) -> None:
        """Apply the human's force for the coming control period."""
        x, v = self.hand_state(data)
        if self._v_prev is not None and t > self._t_prev:
            self._a = (v - self._v_prev) / (t - self._t_prev)
        self._v_prev, self._t_prev = v, t
        self.last_x = x
        params = self.human.parameters(t)
        m_arm = np.diag(params["mass"])
        self.last_params = (m_arm, np.diag(params["damping"]), np.diag(params["stiffness"]))
        m_body = float(np.mean(m_arm))
        if m_body != self._m_body:          # the human's mass changed (scenario changes)
            model.body_mass[self.body] = m_body
            self._m_body = m_body
        # HumanArm.force(t, x, v, a) = K(x_h - x) + D(v_h - v) - M a: the point mass supplies
        # -m_body a inside the physics step, so add it back; what remains, -(M - m_body) a, is
        # the per-axis anisotropy of the arm mass (zero for an isotropic arm).
        f = self.human.force(t, x, v, self._a) + m_body * self._a
        self.muscle_force[:] = f
        data.xfrc_applied[self.body, :3] = f
        data.xfrc_applied[self.body, 2] += m_body * GRAVITY   # the human holds their own arm
        data.xfrc_applied[self.body, 3:] = 0.0

    def interaction_force(self, data) -> np.ndarray:
        """Force the human applies to the object (3,) [N], base frame (from the hand sensor)."""
        R = data.site_xmat[self.site].reshape(3, 3)
        # the sensor reads the force the object exerts on the hand, in the hand-site frame
        return -(R @ data.sensordata[self._sadr:self._sadr + 3])
