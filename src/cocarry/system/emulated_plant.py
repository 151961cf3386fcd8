"""The emulated UR10e's arm: a scenario's co-carrying scene (``cocarry emulate-ur --scenario``).

The one adapter between the controller emulator (:mod:`cocarry.robot.emulator`, which must not
import :mod:`cocarry.system`) and the simulation. It implements the emulator's
:class:`~cocarry.robot.emulator.plant.Plant` interface with the scenario's scene, simulated human
and carried object, and uses only :func:`~cocarry.system.runner.build_run`,
:func:`~cocarry.system.runner.attach_human` and the simulation backend's ``start`` / ``read`` /
``command_pose`` / ``wait_period`` / ``stop``, so that the simulation's internals can change
behind it.
"""

from __future__ import annotations

import numpy as np

from ..robot.emulator.plant import PlantState
from .runner import attach_human, build_run
from .scenario import Scenario

__all__ = ["ScenePlant"]


class ScenePlant:
    """The simulated UR10e of ``scen``'s scene as the emulator's plant.

    Every :meth:`reset` (a control script was uploaded) restarts the scene: arm at the
    scenario's start pose, the human at the object's far end, the scenario's clock at 0. The
    human then follows the scenario's intended path (holding its end pose afterwards). The
    payload the emulated controller removes from the wrench is the carried object (mass at half
    its length along the flange z axis, as the simulation's gravity compensation assumes).
    """

    def __init__(self, scen: Scenario):
        self.scen = scen
        self.dt = float(scen.dt)
        obj = scen["object"]
        self.payload_mass = 0.0 if obj["kind"] == "massless" else float(obj["mass"])
        self.payload_cog = np.array([0.0, 0.0, float(obj["length"]) / 2.0])
        self._model, self._backend, _pipeline, self._n = build_run(scen)

    @staticmethod
    def _state(s) -> PlantState:
        return PlantState(t=float(s.t), q=s.q, qd=s.qd, position=s.tcp_position, quat=s.tcp_quat,
                          wrench=s.wrench)

    def reset(self) -> PlantState:
        attach_human(self.scen, self._model, self._backend, self._n)
        return self._state(self._backend.start())

    def step(self, position, quat) -> PlantState:
        b = self._backend
        b.command_pose(position, quat)
        b.wait_period()
        return self._state(b.read())

    def close(self) -> None:
        self._backend.stop()
