"""What drives the emulated robot: the :class:`Plant` interface and a kinematic plant.

The emulated controller (:mod:`.controller`) computes, every 2 ms controller cycle, the TCP pose
the arm is servoed to (after the servoj lookahead/gain approximation, a stop ramp, or free drive)
and hands it to a plant, which advances one cycle and reports the arm's state. Two plants:

* the simulated UR10e in the co-carrying scene with the simulated human and the carried object
  (:mod:`cocarry.system.emulated_plant`; ``cocarry emulate-ur --scenario NAME``), the one that
  makes ``servoL`` really move a MuJoCo arm and the wrench come from the simulated human;
* :class:`KinematicPlant` here: the TCP *is* the commanded pose and the wrench is the payload's
  weight plus a constant external force (``--plant kinematic``), for protocol tests that need no
  physics.

The protocol package never imports :mod:`cocarry.system`; the scene plant implements this
interface from there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ... import GRAVITY
from ..._validation import as_vector, positive
from ...geometry import quat_to_mat

__all__ = ["KinematicPlant", "Plant", "PlantState", "payload_wrench"]


@dataclass
class PlantState:
    """The arm after a cycle, all in the **base** frame.

    t: plant time [s] (restarts with :meth:`Plant.reset`); q, qd: joints (6,) [rad], [rad/s];
    position (3,) [m] and quat (4,) ``[w, x, y, z]``: TCP pose; wrench (6,): the *raw* external
    wrench on the tool at the TCP [N, N·m], base-frame axes, payload weight included (what the
    wrist sensor feels, before the controller removes the configured payload and the zero offset).
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    wrench: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """The arm behind the emulated controller.

    ``dt`` is the controller cycle [s]; ``payload_mass`` [kg] and ``payload_cog`` (3,) [m, flange
    frame] the payload that carries the sensor load (the controller's default payload setting).
    """

    dt: float
    payload_mass: float
    payload_cog: np.ndarray

    def reset(self) -> PlantState:
        """Back to the start (a new session: arm at home, at rest); the first state."""
        ...

    def step(self, position: np.ndarray, quat: np.ndarray) -> PlantState:
        """Servo the TCP toward ``position`` / ``quat`` (base frame) for a cycle; the new state."""
        ...

    def close(self) -> None:
        """Release the plant (idempotent)."""
        ...


def payload_wrench(mass: float, cog, quat) -> np.ndarray:
    """The wrench a payload of ``mass`` with centre of mass ``cog`` (flange frame) puts on the
    sensor at the TCP at rest, base-frame axes: force ``m g`` (down), torque ``(R cog) × m g``."""
    f = np.array([0.0, 0.0, -GRAVITY * mass])
    lever = quat_to_mat(np.asarray(quat, float)) @ np.asarray(cog, float)
    return np.concatenate([f, np.cross(lever, f)])


class KinematicPlant:
    """A massless arm whose TCP is exactly the commanded pose (no joints: ``q`` stays at
    ``q_home``, ``qd`` zero); the wrench is the payload's weight plus ``external_force`` (N, base
    frame). For protocol tests; the physics lives in the scene plant."""

    def __init__(self, position=(0.5, -0.2, 0.5), quat=(0.0, 1.0, 0.0, 0.0), *,
                 dt: float = 0.002, payload_mass: float = 0.0, payload_cog=(0.0, 0.0, 0.0),
                 external_force=(0.0, 0.0, 0.0),
                 q_home=(0.0, -1.57, 1.57, -1.57, -1.57, 0.0)):
        self.dt = positive(dt, "dt")
        self.home_position = as_vector(position, "position", 3)
        q = as_vector(quat, "quat", 4)
        self.home_quat = q / np.linalg.norm(q)
        self.payload_mass = positive(payload_mass, "payload_mass", allow_zero=True)
        self.payload_cog = as_vector(payload_cog, "payload_cog", 3)
        self.external_force = as_vector(external_force, "external_force", 3)
        self.q_home = as_vector(q_home, "q_home", 6)
        self._t = 0.0
        self._pos = self.home_position.copy()
        self._quat = self.home_quat.copy()

    def _state(self) -> PlantState:
        w = payload_wrench(self.payload_mass, self.payload_cog, self._quat)
        w[:3] += self.external_force
        return PlantState(t=self._t, q=self.q_home.copy(), qd=np.zeros(6),
                          position=self._pos.copy(), quat=self._quat.copy(), wrench=w)

    def reset(self) -> PlantState:
        self._t = 0.0
        self._pos = self.home_position.copy()
        self._quat = self.home_quat.copy()
        return self._state()

    def step(self, position, quat) -> PlantState:
        self._pos = np.asarray(position, float).copy()
        q = np.asarray(quat, float)
        self._quat = q / np.linalg.norm(q)
        self._t += self.dt
        return self._state()

    def close(self) -> None:
        pass
