"""The simulated human acting on the co-carrying scene (computation:
:func:`cocarry.core.human.coupling_apply` / :func:`~cocarry.core.human.coupling_read`).

Once per control period the coupling reads the hand's position and velocity from MuJoCo, asks
the :class:`~cocarry.human.HumanArm` law for its force and writes it to the hand body's
``xfrc_applied`` (the arm's ``− M_h ẍ`` term is the hand's point mass, see
:mod:`cocarry.system.scene`); after the physics step it reads the force the human applies to
the object from the hand's force sensor. The simulation backend
(:class:`cocarry.robot.sim_backend.SimBackend`, ``human=``) calls both inside its period.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import GRAVITY
from ..core import human as core
from .arm import HumanArm

__all__ = ["HAND_BODY", "HAND_FORCE_SENSOR", "HAND_SITE", "HumanCoupling"]

HAND_BODY = "hand"
"""The scene's hand body (a point mass at the object's human end)."""
HAND_SITE = "hand"
HAND_FORCE_SENSOR = "hand_force"


class HumanCoupling:
    """Couples a :class:`HumanArm` (three-parameter model, sampled intention) to the hand body
    of a compiled scene (bodies/sites named :data:`HAND_BODY`, :data:`HAND_SITE`, force sensor
    :data:`HAND_FORCE_SENSOR`)."""

    def __init__(self, model: mujoco.MjModel, human: HumanArm):
        self.model = model
        self.human = human
        self.arm_p, self.arm_s, self.intention = human.core_arrays
        self.body = model.body(HAND_BODY).id
        self.site = model.site(HAND_SITE).id
        self.p = core.COUPLING_PARAMS.new(
            hand_body=self.body, hand_site=self.site,
            hand_sadr=model.sensor(HAND_FORCE_SENSOR).adr[0],
            obj_site=int(mujoco.mjtObj.mjOBJ_SITE), gravity=GRAVITY)
        self.s = core.COUPLING_STATE.new()

    @property
    def core_arrays(self):
        """``(coupling params, coupling state, arm params, arm state, intention)``."""
        return self.p, self.s, self.arm_p, self.arm_s, self.intention

    def reset(self) -> None:
        """Forget the finite-difference state (call at the start of a run)."""
        self.s[:] = 0.0
        self.human.reset()

    def hand_state(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Hand position and linear velocity (3,) each, base (= world) frame, of ``data`` (an
        inspection helper: MuJoCo's own site position and velocity)."""
        vel6 = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self.site, vel6, 0)
        return data.site_xpos[self.site].copy(), vel6[3:].copy()

    def _get(self, key):
        return core.COUPLING_STATE.get(self.s, key)

    @property
    def last_x(self) -> np.ndarray:
        """The hand position during the last period [m, base frame]."""
        return self._get("last_x")

    @property
    def muscle_force(self) -> np.ndarray:
        """The force applied to the hand body in the last period [N]."""
        return self._get("muscle")

    @property
    def interaction(self) -> np.ndarray:
        """The force the human applied to the object, read after the last period [N]."""
        return self._get("interaction")

    @property
    def last_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Diagonals of the human's mass, damping, stiffness in the last period."""
        S = core.ARM_STATE
        return tuple(np.diag(S.get(self.arm_s, k)) for k in ("mass", "damping", "stiffness"))
