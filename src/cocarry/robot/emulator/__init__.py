"""An emulated UR controller that the real ur_rtde client can talk to (``cocarry emulate-ur``).

It speaks the controller's side of the real protocols over TCP, so the unmodified ur_rtde 1.6.5
``RTDEControlInterface`` / ``RTDEReceiveInterface`` connect to it as to a UR10e:

* RTDE protocol v2 on port 30004 (:mod:`cocarry.robot.rtde_protocol`): protocol version,
  controller version, output and input recipes with their types, start/pause, output packages
  at the frequency each client asked for, input packages into the registers, text messages;
* the dashboard server on 29999 (the commands ur_rtde sends: ``PolyscopeVersion``, ``get serial
  number``, ``is in remote control``, ``stop``, ``programState``, ``unlock protective stop``,
  ``close safety popup``, ``robotmode``, ``safetystatus``, ...);
* URScript on 30003 (and 30002/30001): the uploaded ur_rtde control script is *recognised*, not
  interpreted; its command-register protocol is re-implemented in :mod:`.controller`.

The arm behind it is a :class:`~.plant.Plant`: the simulated UR10e in the co-carrying scene
(:mod:`cocarry.system.emulated_plant`) or the :class:`~.plant.KinematicPlant`. Faults can be
injected (:mod:`.faults`); the emulator counts what the client sent and what the emulated script
executed (:class:`~.controller.Stats`). This package never imports :mod:`cocarry.system`.

>>> from cocarry.robot.emulator import EmulatorServer, KinematicPlant, UrController
>>> server = EmulatorServer(UrController(KinematicPlant()), host="127.0.0.5")  # doctest: +SKIP
>>> server.start()                                                               # doctest: +SKIP
"""

from .controller import RuntimeState, UrController
from .faults import FAULTS, FaultSpec, parse_fault
from .plant import KinematicPlant, Plant, PlantState, payload_wrench
from .server import EmulatorServer

__all__ = ["FAULTS", "EmulatorServer", "FaultSpec", "KinematicPlant", "Plant", "PlantState",
           "RuntimeState", "UrController", "parse_fault", "payload_wrench"]
