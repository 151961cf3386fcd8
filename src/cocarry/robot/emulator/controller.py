"""The emulated UR controller: registers, the control script's command protocol, safety, motion.

One :meth:`UrController.tick` is one 2 ms controller cycle. It reads the RTDE input registers the
clients wrote (:meth:`UrController.write_inputs`, called from the server's connection threads),
runs one pass of the ur_rtde control script's main loop, moves the servo target and steps the
:class:`~cocarry.robot.emulator.plant.Plant`, and returns the output variables of the cycle.

**The control script is not interpreted.** ``rtde_control.script`` of ur_rtde 1.6.5 is recognised
when it is uploaded, and its command-register protocol is re-implemented here: every cycle
(``sync()``) the script reads the command from ``input_int_register_0`` (plus the register offset
the client injected, 0 or 24); the real-time commands (servoL 24, servoJ 11, speedJ 9, speedL 10,
forceMode 6, ...) are processed at once and the script writes *ready* (1) to
``output_int_register_0``; any other command is processed once (``executing_cmd``), then *done*
(2) is written and kept until the client clears the register (command 0), which makes it ready
again. servoStop (16) and speedStop (15) run ``stopl(a)``: the script is busy until the TCP has
decelerated to rest. stopScript (255) ends the program. setWatchdog (35) arms
``rtde_set_watchdog("input_int_register_0", f, "stop")``: the program is stopped when no RTDE
input package containing that register arrives for ``1/f`` s.

**servoj approximation.** The UR's servoj is not published; the emulator uses, per cycle, a
first-order *lookahead* filter of the servoL target with time constant ``lookahead_time`` (the
filter delays a ramp by about that long, as measured on a UR10e: about 30 ms at 0.03) followed by
a proportional tracker with rate ``gain`` [1/s] (fraction ``min(1, gain · dt)`` of the remaining
error per cycle), both in Cartesian space (position linearly, orientation by slerp). The plant
then does the rest (the scene plant: the simulation backend's IK and joint PD).

**Wrench.** ``actual_TCP_force`` is the plant's raw wrench minus the configured payload's weight
(:func:`~cocarry.robot.emulator.plant.payload_wrench`) minus the offset taken by zeroFtSensor,
plus an injected bias: at the TCP, base-frame axes, like a UR. ``ft_raw_wrench`` is the raw
reading in flange-frame axes.
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..rtde_frames import quat_slerp, quat_to_matrix, quat_to_rotvec, rotvec_to_quat
from .faults import FaultSpec
from .plant import Plant, PlantState, payload_wrench

__all__ = ["RT_COMMANDS", "RuntimeState", "SAFETY_BITS", "UrController"]

# ur_rtde RTDE::RobotCommand::Type values the script treats as real-time (rtde_control.script)
RT_COMMANDS = frozenset((24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71))
SERVOL, SERVOJ, SPEEDJ, SPEEDL, FORCE_MODE = 24, 11, 9, 10, 6
FORCE_MODE_STOP, ZERO_FT, SPEED_STOP, SERVO_STOP, SET_PAYLOAD = 7, 8, 15, 16, 17
TEACH_MODE, END_TEACH_MODE, PROTECTIVE_STOP, SET_WATCHDOG = 18, 19, 31, 35
FREEDRIVE_MODE, END_FREEDRIVE_MODE, GET_FREEDRIVE_STATUS, STOP_SCRIPT = 52, 53, 54, 255
COMMAND_NAMES = {0: "no_cmd", SERVOL: "servoL", SERVOJ: "servoJ", SPEEDJ: "speedJ",
                 SPEEDL: "speedL", FORCE_MODE: "forceMode", FORCE_MODE_STOP: "forceModeStop",
                 ZERO_FT: "zeroFtSensor", SPEED_STOP: "speedStop", SERVO_STOP: "servoStop",
                 SET_PAYLOAD: "setPayload", TEACH_MODE: "teachMode",
                 END_TEACH_MODE: "endTeachMode", PROTECTIVE_STOP: "triggerProtectiveStop",
                 SET_WATCHDOG: "setWatchdog", FREEDRIVE_MODE: "freedriveMode",
                 END_FREEDRIVE_MODE: "endFreedriveMode",
                 GET_FREEDRIVE_STATUS: "getFreedriveStatus", STOP_SCRIPT: "stopScript"}


class RuntimeState:
    """``runtime_state`` values (RTDE guide)."""

    STOPPING, STOPPED, PLAYING, PAUSING, PAUSED, RESUMING = range(6)
    NAMES = ("STOPPING", "STOPPED", "PLAYING", "PAUSING", "PAUSED", "RESUMING")


SAFETY_BITS = {"normal": 0, "reduced": 1, "protective_stopped": 2, "recovery": 3,
               "safeguard_stopped": 4, "system_emergency_stopped": 5,
               "robot_emergency_stopped": 6, "emergency_stopped": 7, "violation": 8,
               "fault": 9, "stopped_due_to_safety": 10}
SAFETY_MODE = {"NORMAL": 1, "PROTECTIVE_STOP": 3, "ROBOT_EMERGENCY_STOP": 7}
ROBOT_MODE_RUNNING = 7
JOINT_RUNNING = 253

STOP_DECELERATION = 10.0
"""Deceleration [m/s²] of the stop when the program ends, a safety stop or the watchdog fires."""
FREE_DRIVE_MASS, FREE_DRIVE_DAMPING = 8.0, 40.0
"""Free drive (teach mode) is emulated as a mass-damper driven by the reported force,
``M v' + D v = F`` [kg], [N·s/m] (40 N hold it at 1 m/s); without the mass the velocity jumps
with the force and the carried object's inertia makes the loop unstable."""
FREE_DRIVE_MAX_SPEED = 1.0
"""Free drive speed limit [m/s] (a typical safety-configuration TCP speed limit)."""
REACH = 1.3
"""servoL targets farther than this from the base fail IK and stop the program [m]."""


@dataclass
class Stats:
    """Counters and events reported by the emulator (``--stats FILE``, ``stats`` on stdin)."""

    servol_received: int = 0
    """RTDE packages carrying a servoL command (24 in ``input_int_register_0``)."""
    servol_executed: int = 0
    """servoL packages the script read in a cycle (a package overwritten before the next cycle,
    e.g. by a watchdog kick, is never executed)."""
    packages_by_recipe: dict = field(default_factory=dict)
    commands_executed: dict = field(default_factory=dict)
    script_uploads: int = 0
    other_programs: int = 0
    rtde_connections: int = 0
    dashboard_commands: dict = field(default_factory=dict)
    watchdog_fired: int = 0
    ticks: int = 0
    overruns: int = 0
    events: list = field(default_factory=list)


class UrController:
    """The emulated controller (see the module docstring).

    Parameters
    ----------
    plant: the arm (:class:`~cocarry.robot.emulator.plant.Plant`).
    version: ``(major, minor, bugfix, build)`` reported to RTDE and the dashboard.
    serial: the robot's serial number (dashboard ``get serial number``).
    remote_control: dashboard ``is in remote control`` answer.
    restart_on_upload: a newly uploaded control script restarts the plant (the scenario) from
        its start, so every client session sees the same scene.
    seed: random seed (jitter, garbage).
    """

    def __init__(self, plant: Plant, *, version=(5, 15, 0, 0), serial: str = "20235500001",
                 remote_control: bool = True, restart_on_upload: bool = True, seed: int = 0):
        self.plant = plant
        self.dt = float(plant.dt)
        self.version = tuple(int(v) for v in version)
        self.serial = serial
        self.remote_control = bool(remote_control)
        self.restart_on_upload = bool(restart_on_upload)
        self.rng = random.Random(seed)
        self.lock = threading.RLock()
        self.stats = Stats()
        self.on_event = None
        """``f(event_dict)`` called for every event (the server prints them)."""
        self.t0_wall = time.time()
        self.k = 0
        self.in_int = [0] * 48
        self.in_double = [0.0] * 48
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self._in_seq = 0
        self._last_in_update = 0.0
        self._servol_seq = -1
        self.payload_mass = float(plant.payload_mass)
        self.payload_cog = np.asarray(plant.payload_cog, float).copy()
        self.pending_faults: list[FaultSpec] = []
        self.t_script: float | None = None
        self.t_servo: float | None = None
        self.stale = False
        self.silent = False
        self.latency = 0.0
        self.jitter = 0.0
        self.bias = np.zeros(3)
        self.network_actions: list[tuple[str, float | None]] = []
        """Faults for the server to carry out (drop, garbage), taken by :meth:`take_actions`."""
        self._reset_robot()
        self._state = self.plant.reset()
        self._hold_at_state()
        self._prev_pos = self._state.position.copy()
        self._rotvec = quat_to_rotvec(self._state.quat)
        self._frozen_t = 0.0

    # ------------------------------------------------------------------ state
    def _reset_robot(self) -> None:
        self.runtime_state = RuntimeState.STOPPED
        self.program_name = "<unnamed>"
        self.script_running = False
        self.reg_offset = 0
        self.executing_cmd = False
        self.busy: str | None = None
        self.mode = "hold"
        self.servo = {"lookahead": 0.1, "gain": 300.0, "target": None}
        self.free_axes = np.ones(6)
        self.watchdog_hz: float | None = None
        self.protective_stop = False
        self.estop = False
        self.zero_offset = np.zeros(6)
        self._ramp = None

    def _hold_at_state(self) -> None:
        s = self._state
        self.cmd_pos, self.cmd_quat = s.position.copy(), s.quat.copy()
        self.ref_pos, self.ref_quat = s.position.copy(), s.quat.copy()
        self._cmd_vel = np.zeros(3)

    def now(self) -> float:
        """Controller time [s] (cycles × dt)."""
        return self.k * self.dt

    def event(self, text: str, **extra) -> None:
        """Record an event (controller time and wall-clock time); :attr:`on_event` sees it."""
        ev = {"t": round(self.now(), 4), "wall": time.time(), "event": text, **extra}
        self.stats.events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    # ------------------------------------------------------------------ inputs
    def write_inputs(self, values: dict, recipe_id: int) -> None:
        """An RTDE input data package (called from a connection thread)."""
        with self.lock:
            if self.silent:
                return
            key0 = f"input_int_register_{self.reg_offset}"
            for name, v in values.items():
                if name.startswith("input_int_register_"):
                    self.in_int[int(name.rsplit("_", 1)[1])] = int(v)
                elif name.startswith("input_double_register_"):
                    self.in_double[int(name.rsplit("_", 1)[1])] = float(v)
            st = self.stats
            st.packages_by_recipe[recipe_id] = st.packages_by_recipe.get(recipe_id, 0) + 1
            if key0 in values:
                self._in_seq += 1
                self._last_in_update = self.now()
                if int(values[key0]) == SERVOL:
                    st.servol_received += 1

    # ------------------------------------------------------------------ script
    def start_script(self, reg_offset: int, name: str = "rtde_control") -> bool:
        """The ur_rtde control script was uploaded: (re)start it. ``False`` if the robot cannot
        run a program (safety stop active)."""
        with self.lock:
            if self.protective_stop or self.estop:
                self.event("program refused: robot is safety stopped")
                return False
            self.stats.script_uploads += 1
            self.event("script uploaded", reg_offset=reg_offset)
            if self.restart_on_upload:
                self._state = self.plant.reset()
                self._prev_pos = self._state.position.copy()
            self._hold_at_state()
            self.mode = "hold"
            self._ramp = None
            self.reg_offset = int(reg_offset)
            self.script_running = True
            self.executing_cmd = False
            self.busy = None
            self.watchdog_hz = None
            self.program_name = name
            self.runtime_state = RuntimeState.PLAYING
            self.out_int[self.reg_offset + 2] = 0
            self.out_int[self.reg_offset] = 1      # reset_async_progress(); signal_ready()
            self._servol_seq = self._in_seq         # a stale servoL in the register is not new
            if self.t_script is None:
                self.t_script = self.now()
            return True

    def stop_program(self, why: str, runtime=RuntimeState.STOPPED) -> None:
        """End (or pause) the program; the arm stops with :data:`STOP_DECELERATION`."""
        with self.lock:
            if self.script_running:
                self.event(f"program stopped: {why}")
            self.script_running = False
            self.runtime_state = runtime
            self.watchdog_hz = None
            self.busy = None
            self.executing_cmd = False
            if self.mode in ("servo", "freedrive", "ramp"):
                self._start_ramp(STOP_DECELERATION, None)

    def _start_ramp(self, decel: float, on_done) -> None:
        self.mode = "ramp"
        self._ramp = (max(float(decel), 1e-3), on_done)

    def _process(self, cmd: int) -> bool:
        """One command (rtde_control.script ``process_cmd``); ``False`` ends the program."""
        st = self.stats
        name = COMMAND_NAMES.get(cmd, str(cmd))
        st.commands_executed[name] = st.commands_executed.get(name, 0) + 1
        off = self.reg_offset
        d = self.in_double
        i = self.in_int
        if cmd == SERVOL:
            pose = d[off:off + 6]
            if np.linalg.norm(pose[:3]) > REACH:
                self.event("servoL target out of reach: get_inverse_kin failed", pose=pose)
                return False
            if self.mode != "servo":
                self.ref_pos, self.ref_quat = self.cmd_pos.copy(), self.cmd_quat.copy()
            self.servo = {"target": (np.array(pose[:3]), rotvec_to_quat(pose[3:6])),
                          "time": d[off + 8], "lookahead": min(max(d[off + 9], 0.03), 0.2),
                          "gain": min(max(d[off + 10], 100.0), 2000.0)}
            self.mode = "servo"
            if self.t_servo is None:
                self.t_servo = self.now()
                self.event("first servoL")
        elif cmd in (SERVO_STOP, SPEED_STOP):
            self.event(name, deceleration=d[off])
            if self.mode in ("servo", "ramp", "speed"):
                self.busy = name
                self._start_ramp(d[off], self._done_busy)
            else:
                self.mode = "hold"
        elif cmd == ZERO_FT:
            self.zero_offset = self._compensated(self._state, with_zero=False)
            self.event("zeroFtSensor")
        elif cmd == SET_PAYLOAD:
            self.payload_mass = float(d[off])
            cog = np.array(d[off + 1:off + 4])
            if np.any(cog != 0.0):
                self.payload_cog = cog
        elif cmd in (TEACH_MODE, FREEDRIVE_MODE):
            self.free_axes = np.ones(6) if cmd == TEACH_MODE else \
                np.array([float(i[off + 1 + k] != 0) for k in range(6)])
            self.mode = "freedrive"
            self.event(name)
        elif cmd in (END_TEACH_MODE, END_FREEDRIVE_MODE):
            if self.mode == "freedrive":
                self.mode = "hold"
            self.event(name)
        elif cmd == GET_FREEDRIVE_STATUS:
            self.out_int[off + 1] = 1 if self.mode == "freedrive" else 0
        elif cmd == PROTECTIVE_STOP:
            self.apply_fault(FaultSpec("protective_stop"))
            return True
        elif cmd == SET_WATCHDOG:
            self.watchdog_hz = float(d[off])
            self._last_in_update = self.now()
            self.event("setWatchdog", hz=self.watchdog_hz)
        elif cmd == STOP_SCRIPT:
            self.event("stopScript")
            return False
        elif cmd == FORCE_MODE:
            self.event("forceMode (accepted; force control is not emulated: the arm holds)") \
                if st.commands_executed[name] == 1 else None
        return True

    def _done_busy(self) -> None:
        self.busy = None
        self.mode = "hold"
        self.out_int[self.reg_offset] = 2               # signal_done_with_cmd()

    def _script_cycle(self) -> None:
        """One pass of the script's main loop (``while keep_running: cmd = rtde_cmd() ...``)."""
        if not self.script_running or self.busy is not None:
            return
        off = self.reg_offset
        cmd = self.in_int[off]
        seq = self._in_seq
        if cmd in RT_COMMANDS:
            if cmd == SERVOL:
                if seq == self._servol_seq:
                    return self._rt_ready()            # same package as last cycle: re-servo
                self._servol_seq = seq
                self.stats.servol_executed += 1
            keep = self._process(cmd)
            self._rt_ready()
        elif cmd == 0:
            self.executing_cmd = False
            self.out_int[off] = 1
            return
        else:
            if self.executing_cmd:
                return
            self.executing_cmd = True
            keep = self._process(cmd)
            if keep and self.busy is None:
                self.out_int[off] = 2
        if not keep:
            self.event("control script terminated")
            self.stop_program("the script ended")

    def _rt_ready(self) -> None:
        self.out_int[self.reg_offset] = 1

    # ------------------------------------------------------------------ faults
    def schedule(self, spec: FaultSpec) -> None:
        """Fire ``spec`` at its time (or at once when it has none and ``at_once``)."""
        with self.lock:
            self.pending_faults.append(spec)

    def _due(self, spec: FaultSpec) -> bool:
        ref = {"start": 0.0, "script": self.t_script, "servo": self.t_servo}[spec.clock]
        if ref is None:
            return False
        return self.now() >= ref + (spec.t or 0.0)

    def apply_fault(self, spec: FaultSpec) -> None:
        """Inject a fault now (see :data:`~cocarry.robot.emulator.faults.FAULTS`)."""
        with self.lock:
            n = spec.name
            self.event(f"fault {spec}", tcp=[round(float(x), 5) for x in self._state.position])
            if n == "protective_stop":
                self.protective_stop = True
                self.stop_program("protective stop", runtime=RuntimeState.PAUSED)
                self._start_ramp(STOP_DECELERATION, None)
            elif n == "estop":
                self.estop = True
                self.stop_program("emergency stop")
                self._start_ramp(STOP_DECELERATION * 3, None)
            elif n == "script_stop":
                self.stop_program("stopped from the teach pendant")
            elif n == "silence":
                self.silent = True
            elif n == "stale":
                self.stale = True
                self._frozen_t = self.now()
            elif n == "latency":
                self.latency = (20.0 if spec.value is None else spec.value) / 1e3
            elif n == "jitter":
                self.jitter = (10.0 if spec.value is None else spec.value) / 1e3
            elif n == "bias":
                self.bias = self.bias + np.asarray(spec.value, float)
            elif n == "clear":
                self.silent = self.stale = False
                self.latency = self.jitter = 0.0
                self.bias = np.zeros(3)
            elif n in ("drop", "garbage"):
                self.network_actions.append((n, spec.value))

    def take_actions(self) -> list:
        """Network faults due (for the server)."""
        with self.lock:
            acts, self.network_actions = self.network_actions, []
            return acts

    def reset(self) -> None:
        """Clear every fault, safety stop and counter, stop the program, restart the plant."""
        with self.lock:
            self.stats = Stats()
            self.event("reset")
            self.silent = self.stale = False
            self.latency = self.jitter = 0.0
            self.bias = np.zeros(3)
            self.pending_faults.clear()
            self.t_script = self.t_servo = None
            self._reset_robot()
            self._state = self.plant.reset()
            self._hold_at_state()

    def unlock_protective_stop(self) -> bool:
        """Dashboard ``unlock protective stop``: clears it; the program stays stopped."""
        with self.lock:
            if not self.protective_stop:
                return False
            self.protective_stop = False
            self.runtime_state = RuntimeState.STOPPED
            self.event("protective stop unlocked")
            return True

    # ------------------------------------------------------------------ motion
    def _compensated(self, s: PlantState, with_zero: bool = True) -> np.ndarray:
        w = s.wrench - payload_wrench(self.payload_mass, self.payload_cog, s.quat)
        w[:3] += self.bias            # a sensor offset: zeroFtSensor removes it too
        if with_zero:
            w = w - self.zero_offset
        return w

    def _motion_target(self) -> tuple[np.ndarray, np.ndarray]:
        dt = self.dt
        if self.mode == "servo" and self.servo.get("target") is not None:
            tp, tq = self.servo["target"]
            a = min(1.0, dt / self.servo["lookahead"])
            g = min(1.0, self.servo["gain"] * dt)
            self.ref_pos = self.ref_pos + a * (tp - self.ref_pos)
            self.ref_quat = quat_slerp(self.ref_quat, tq, a)
            new_pos = self.cmd_pos + g * (self.ref_pos - self.cmd_pos)
            self.cmd_quat = quat_slerp(self.cmd_quat, self.ref_quat, g)
        elif self.mode == "ramp" and self._ramp is not None:
            decel, on_done = self._ramp
            v = self._cmd_vel
            speed = float(np.linalg.norm(v))
            new_speed = max(0.0, speed - decel * dt)
            new_pos = self.cmd_pos + (v * (new_speed / speed) * dt if speed > 0 else 0.0)
            if new_speed == 0.0:
                self._ramp = None
                self.mode = "hold"
                if on_done is not None:
                    on_done()
        elif self.mode == "freedrive":
            f = self._compensated(self._state)[:3] * self.free_axes[:3]
            v = self._cmd_vel + dt / FREE_DRIVE_MASS * (f - FREE_DRIVE_DAMPING * self._cmd_vel)
            sp = float(np.linalg.norm(v))
            if sp > FREE_DRIVE_MAX_SPEED:
                v *= FREE_DRIVE_MAX_SPEED / sp
            new_pos = self.cmd_pos + v * dt
        else:
            new_pos = self.cmd_pos
        self._cmd_vel = (new_pos - self.cmd_pos) / dt
        self.cmd_pos = np.asarray(new_pos, float)
        return self.cmd_pos, self.cmd_quat

    # ------------------------------------------------------------------ cycle
    def tick(self) -> dict:
        """One controller cycle; the output variables (see :meth:`outputs`).

        The plant is stepped first, with the command of the previous cycle; then the script
        reads the registers, and the outputs are sent right after. So the script reads what the
        clients sent up to the end of the cycle's slow part (the plant), and a client that
        answers each output package has nearly a full period for its reply."""
        state = self.plant.step(self.cmd_pos, self.cmd_quat)
        with self.lock:
            self._state = state
            self.k += 1
            self.stats.ticks += 1
            now = self.now()
            for spec in [s for s in self.pending_faults if self._due(s)]:
                self.pending_faults.remove(spec)
                self.apply_fault(spec)
            if (self.watchdog_hz and self.script_running
                    and now - self._last_in_update > 1.0 / self.watchdog_hz):
                self.stats.watchdog_fired += 1
                self.event("watchdog expired", hz=self.watchdog_hz,
                           silent_for=round(now - self._last_in_update, 4))
                self.stop_program("RTDE watchdog")
            self._script_cycle()
            self._motion_target()
            return self.outputs()

    def outputs(self) -> dict:
        """Current values of the output variables (unknown ones are zero)."""
        s = self._state
        self._rotvec = quat_to_rotvec(s.quat, near=self._rotvec)
        speed = (s.position - self._prev_pos) / self.dt
        self._prev_pos = s.position.copy()
        bits = 0
        if self.protective_stop:
            bits |= 1 << SAFETY_BITS["protective_stopped"]
        if self.estop:
            bits |= (1 << SAFETY_BITS["robot_emergency_stopped"]) | \
                (1 << SAFETY_BITS["emergency_stopped"]) | \
                (1 << SAFETY_BITS["stopped_due_to_safety"])
        if not bits:
            bits = 1 << SAFETY_BITS["normal"]
        safety_mode = SAFETY_MODE["ROBOT_EMERGENCY_STOP" if self.estop else
                                  "PROTECTIVE_STOP" if self.protective_stop else "NORMAL"]
        running = self.runtime_state == RuntimeState.PLAYING
        tcp = [*map(float, s.position), *map(float, self._rotvec)]
        raw_flange = np.concatenate([quat_to_matrix(s.quat).T @ s.wrench[:3],
                                     quat_to_matrix(s.quat).T @ s.wrench[3:]])
        cmd_rotvec = quat_to_rotvec(self.cmd_quat, near=self._rotvec)
        return {
            "timestamp": self._frozen_t if self.stale else self.now(),
            "actual_q": list(map(float, s.q)), "actual_qd": list(map(float, s.qd)),
            "target_q": list(map(float, s.q)), "target_qd": list(map(float, s.qd)),
            "actual_TCP_pose": tcp,
            "target_TCP_pose": [*map(float, self.cmd_pos), *map(float, cmd_rotvec)],
            "actual_TCP_speed": [*map(float, speed), 0.0, 0.0, 0.0],
            "target_TCP_speed": [*map(float, self._cmd_vel), 0.0, 0.0, 0.0],
            "actual_TCP_force": list(map(float, self._compensated(s))),
            "ft_raw_wrench": list(map(float, raw_flange)),
            "robot_mode": ROBOT_MODE_RUNNING, "safety_mode": safety_mode,
            "safety_status": safety_mode, "safety_status_bits": bits,
            "robot_status_bits": 1 | (2 if running else 0),
            "runtime_state": self.runtime_state,
            "joint_mode": [JOINT_RUNNING] * 6, "joint_temperatures": [30.0] * 6,
            "speed_scaling": 1.0, "target_speed_fraction": 1.0,
            "actual_main_voltage": 48.0, "actual_robot_voltage": 48.0,
            "actual_execution_time": 0.3,
            "payload": self.payload_mass, "payload_cog": list(map(float, self.payload_cog)),
            **{f"output_int_register_{i}": v for i, v in enumerate(self.out_int)},
            **{f"output_double_register_{i}": v for i, v in enumerate(self.out_double)},
            **{f"input_int_register_{i}": v for i, v in enumerate(self.in_int)},
            **{f"input_double_register_{i}": v for i, v in enumerate(self.in_double)},
        }

    def stats_dict(self) -> dict:
        """The counters and events, plus the current state (JSON-ready)."""
        with self.lock:
            st = self.stats
            d = {k: v for k, v in vars(st).items()}
            d["packages_by_recipe"] = {str(k): v for k, v in st.packages_by_recipe.items()}
            d["runtime_state"] = RuntimeState.NAMES[self.runtime_state]
            d["tcp_position"] = [float(x) for x in self._state.position]
            d["time"] = self.now()
            d["version"] = ".".join(map(str, self.version))
            return d
