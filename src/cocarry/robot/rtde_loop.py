"""The 500 Hz loop of ``cocarry run``, identical for the real UR10e and ``--dry-run``.

::

    with robot:                      # SafeBackend: stops the robot on any exit
        state = robot.start()        # connect, zero the F/T sensor
        pipeline.reset(state)
        for k in range(n_cycles):
            state = robot.read()                 # checked by the SafetyMonitor
            out = pipeline.step(state)           # compliant pose (cocarry.system.Pipeline)
            robot.command_pose(out.p_c, out.q_c) # clamped, then servoL / IK + PD
            robot.wait_period()                  # waitPeriod / physics + pacing; timed

The pipeline only needs ``reset(state)`` and ``step(state) -> out`` with ``out.p_c`` (3,),
``out.q_c`` (4,) and ``out.fault`` ('' when fine); a non-empty ``fault`` stops the robot too.
Every cycle is logged (:data:`LOOP_LOG`), including the pose actually sent after clamping.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .rtde_safety import SafetyStopError

__all__ = ["LOOP_LOG", "LoopResult", "run_pipeline"]

LOOP_LOG: dict[str, tuple[str, ...]] = {
    "robot_t": ("robot_t",),                               # the state's controller timestamp [s]
    "tcp": ("x", "y", "z"),                                # measured TCP position, base [m]
    "tcp_quat": ("qw", "qx", "qy", "qz"),                  # measured TCP orientation, base
    "q": ("q1", "q2", "q3", "q4", "q5", "q6"),             # joint angles [rad]
    "qd": ("qd1", "qd2", "qd3", "qd4", "qd5", "qd6"),      # joint speeds [rad/s]
    "wrench_raw": ("fx_raw", "fy_raw", "fz_raw", "tx_raw", "ty_raw", "tz_raw"),  # base axes
    "p_c": ("pc_x", "pc_y", "pc_z"),                       # compliant position (pipeline)
    "q_c": ("qc_w", "qc_x", "qc_y", "qc_z"),               # compliant orientation (pipeline)
    "cmd_p": ("cmd_x", "cmd_y", "cmd_z"),                  # position sent (after clamping)
    "cmd_q": ("cmd_qw", "cmd_qx", "cmd_qy", "cmd_qz"),     # orientation sent
    "ctrl_us": ("ctrl_us",),                               # pipeline time this cycle [µs]
    # the same in this thread's CPU time [µs]: leaves out the time the OS gave to other
    # processes (on a loaded machine ctrl_us measures the load, ctrl_cpu_us the step)
    "ctrl_cpu_us": ("ctrl_cpu_us",),
}
# pipeline output fields logged when present: log name -> (attribute, columns); names and columns
# as in cocarry.system.runner.LOG_LAYOUT so that the system's metrics apply
_OPTIONAL = {
    "p_d": ("p_d", ("pd_x", "pd_y", "pd_z")),              # desired position (predictor)
    "force": ("force", ("fx", "fy", "fz")),                # compensated + filtered force [N]
    "torque": ("torque", ("tx", "ty", "tz")),              # compensated + filtered torque
    "adm_mass": ("mass", ("M_x", "M_y", "M_z")),           # admittance parameters used
    "adm_damping": ("damping", ("D_x", "D_y", "D_z")),
    "adm_stiffness": ("stiffness", ("K_x", "K_y", "K_z")),
    "tank": ("tank", ("tank",)),                           # energy tank [J]
    "speed_limited": ("speed_limited", ("speed_limited",)),
}


@dataclass
class LoopResult:
    """A finished (or stopped) loop: ``log[name]`` arrays ``(n_cycles, k)`` plus ``t``, the cycle's
    time [s] (``t_0 + k dt``, ``t_0`` the first state's timestamp; strictly increasing, where
    ``robot_t``, the timestamp of the state a cycle read, repeats when the robot's package had not
    changed yet); ``stop_reason`` is ``''`` when all cycles ran; ``stats`` the cycle timing."""

    log: dict[str, np.ndarray]
    n_cycles: int
    stop_reason: str
    stats: dict
    n_clamped: int
    interrupted: bool = False
    info: dict = field(default_factory=dict)

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header and data of ``signals.csv``."""
        header, parts = ["t"], [self.log["t"][:, None]]
        layout = {**LOOP_LOG, **{k: cols for k, (_, cols) in _OPTIONAL.items()}}
        for name, cols in layout.items():
            if name in self.log:
                header += list(cols)
                parts.append(self.log[name])
        return header, np.hstack(parts)


def run_pipeline(robot, pipeline, n_cycles: int, *,
                 on_start: Callable | None = None,
                 on_cycle: Callable | None = None, warmup: int = 20,
                 progress: Callable[[float], None] | None = None) -> LoopResult:
    """Run ``pipeline`` on ``robot`` (a :class:`~cocarry.robot.rtde_backend.SafeBackend`) for
    ``n_cycles``. Never raises for a safety stop or Ctrl-C: the robot is stopped and the result
    says why (``stop_reason``, ``interrupted``). Other exceptions propagate (robot stopped).

    ``on_start(state)`` is called after ``robot.start()`` and before ``pipeline.reset`` (a dry run
    attaches the simulated human there); ``on_cycle(k, state, out)`` at the end of each cycle,
    after ``wait_period`` (extra logging, e.g. the simulated human during that period);
    ``progress(fraction)`` about 50 times. ``warmup`` pipeline steps on the start state (then
    ``reset``) run before the timed loop.
    """
    n = int(n_cycles)
    log = {name: np.full((n, len(cols)), np.nan) for name, cols in LOOP_LOG.items()}
    log["t"] = np.full(n, np.nan)
    every = max(1, n // 50)
    k = -1
    n_logged = 0        # rows of the log filled (a stop inside robot.read() leaves row k empty)
    reason = ""
    interrupted = False
    perf, cpu = time.perf_counter, time.thread_time_ns
    try:
        with robot:
            state = robot.start()
            if on_start is not None:
                on_start(state)
            # warm-up: the first calls of a fresh pipeline pay one-off costs (allocations, lazy
            # imports, caches) that would otherwise make the first cycles overrun
            for _ in range(warmup):
                pipeline.reset(state)
                pipeline.step(state)
            pipeline.reset(state)
            robot.restart_timing()
            dt = float(robot.dt)
            t_first = None
            for k in range(n):
                state = robot.read()
                c0, t0 = cpu(), perf()
                out = pipeline.step(state)
                t1, c1 = perf(), cpu()
                fault = getattr(out, "fault", "")
                if t_first is None:
                    t_first = float(state.t)
                log["t"][k] = t_first + k * dt
                log["robot_t"][k] = state.t
                log["tcp"][k] = state.tcp_position
                log["tcp_quat"][k] = state.tcp_quat
                log["q"][k] = state.q
                log["qd"][k] = state.qd
                log["wrench_raw"][k] = state.wrench
                log["p_c"][k] = out.p_c
                log["q_c"][k] = out.q_c
                log["ctrl_us"][k] = (t1 - t0) * 1e6
                log["ctrl_cpu_us"][k] = (c1 - c0) * 1e-3
                for name, (attr, cols) in _OPTIONAL.items():
                    val = getattr(out, attr, None)
                    if val is not None:
                        if name not in log:
                            log[name] = np.full((n, len(cols)), np.nan)
                        log[name][k] = val
                n_logged = k + 1
                if fault:
                    robot.stop(f"pipeline fault: {fault}")
                    raise SafetyStopError(f"pipeline fault: {fault}")
                robot.command_pose(out.p_c, out.q_c)
                log["cmd_p"][k], log["cmd_q"][k] = robot.last_command
                robot.wait_period()
                if on_cycle is not None:
                    on_cycle(k, state, out)
                if progress is not None and k % every == 0:
                    progress(k / n)
    except SafetyStopError as exc:
        reason = exc.reason
    except KeyboardInterrupt:
        reason = robot.stop_reason or "interrupted (Ctrl-C)"
        interrupted = True
    m = n_logged if reason else n
    log = {name: val[:m] for name, val in log.items()}
    if progress is not None:
        progress(1.0)
    return LoopResult(log=log, n_cycles=m, stop_reason=reason, stats=robot.stats.summary(),
                      n_clamped=robot.monitor.n_clamped, interrupted=interrupted)
