"""Timing of the 500 Hz loop: the controller, the simulated robot and the bare plant.

:func:`bench` runs scenarios (default: the demo, ``thesis-ch6``) through the full loop and times

* the controller step per cycle (p50 / p99 / max, timed inside the compiled loop) and the whole
  loop's real-time factor (simulated / wall time, logging included; median of ``repeat`` runs);
* the controller called from Python once per cycle on the run's own measured states, as the
  real robot's loop calls it (:meth:`Pipeline.step`: state conversion + the same compiled step),
  in wall-clock and in this thread's CPU time;
* the simulated robot alone (IK + joint PD + gravity + physics for one control period) and the
  bare plant (``substeps`` × ``mj_step`` per control period) as the reference of what the
  physics costs by itself.

Wall-clock numbers depend on the machine and on its load; the JSON records both.
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["bench", "bench_loop"]


def _pct(a, q):
    return float(np.percentile(np.asarray(a), q))


def _python_calls(scen, log) -> dict:
    """Replay the run's measured states through a fresh :class:`Pipeline`, one Python call per
    cycle (what ``cocarry run --robot`` does), timing each step in wall-clock and in this
    thread's CPU time [µs] (the CPU time leaves out time the OS gave to other processes)."""
    from ..robot.backend import RobotState
    from .pipeline import Pipeline
    from .runner import no_cyclic_gc

    pipe = Pipeline(scen)
    n = len(log["t"])
    zeros = np.zeros(6)
    states = [RobotState(t=float(log["t"][k]), q=log["q"][k], qd=zeros,
                         tcp_position=log["tcp"][k], tcp_quat=log["tcp_quat"][k],
                         wrench=log["wrench_raw"][k]) for k in range(n)]
    pipe.reset(states[0])
    wall, cpu = np.empty(n), np.empty(n)
    perf, tt = time.perf_counter_ns, time.thread_time_ns
    with no_cyclic_gc():    # as in the run loop
        for k, st in enumerate(states):
            c0, w0 = tt(), perf()
            pipe.step(st)
            w1, c1 = perf(), tt()
            wall[k], cpu[k] = w1 - w0, c1 - c0
    wall, cpu = wall / 1e3, cpu / 1e3
    return {"wall_us_p50": _pct(wall, 50), "wall_us_p99": _pct(wall, 99),
            "cpu_us_p50": _pct(cpu, 50), "cpu_us_p99": _pct(cpu, 99)}


def bench_loop(scen, repeat: int = 3) -> dict:
    """``repeat`` full-loop runs of ``scen``: median real-time factor and the controller-step
    percentiles over all cycles of all runs (``log``: the first run's log)."""
    from .runner import run_scenario

    runs = [run_scenario(scen) for _ in range(max(1, int(repeat)))]
    us = np.concatenate([r.log["ctrl_us"][:, 0] for r in runs])
    rtf = [r.metrics["realtime_factor"] for r in runs]
    return {
        "scenario": scen.name,
        "control_step_us_p50": _pct(us, 50),
        "control_step_us_p99": _pct(us, 99),
        "control_step_us_max": float(np.max(us)),
        "realtime_factor": float(np.median(rtf)),
        "realtime_factor_runs": [float(v) for v in rtf],
        "stable": all(r.metrics["stable"] for r in runs),
        "max_tcp_speed": max(r.metrics["max_tcp_speed"] for r in runs),
        "tcp_speed_limit": runs[0].metrics["tcp_speed_limit"],
        "cycles_per_run": int(len(runs[0].log["t"])),
        "log": runs[0].log,
    }


def bench(scenario=None, *, plant_cycles: int = 2000, repeat: int = 3) -> dict:
    """Run the benchmark of one scenario; returns the dict written by ``cocarry bench --json``
    (headline keys ``control_step_us_*``, ``realtime_factor``)."""
    import mujoco

    from .builtin import builtin_scenario
    from .runner import build_run

    scen = scenario if scenario is not None else builtin_scenario("thesis-ch6")
    head = bench_loop(scen, repeat)
    log = head.pop("log")
    out = dict(head)
    out["python_call"] = _python_calls(scen, log)
    # the simulated robot alone: hold the start pose (IK + PD + gravity + physics per cycle)
    model, backend, _pipeline, _n = build_run(scen)
    st = backend.start()
    times = np.empty(plant_cycles)
    perf = time.perf_counter
    for k in range(plant_cycles):
        t0 = perf()
        backend.command_pose(st.tcp_position, st.tcp_quat)
        backend.wait_period()
        backend.read()
        times[k] = perf() - t0
    out["backend_step_us_p50"] = _pct(times * 1e6, 50)
    out["backend_step_us_p99"] = _pct(times * 1e6, 99)
    # the bare plant: substeps x mj_step per control period, constant torques
    d = mujoco.MjData(model)
    d.qpos[:] = backend.data.qpos
    d.ctrl[:] = backend.data.ctrl
    sub = scen["robot"]["substeps"]
    step = mujoco.mj_step
    for k in range(plant_cycles):
        t0 = perf()
        for _ in range(sub):
            step(model, d)
        times[k] = perf() - t0
    out["plant_step_us_p50"] = _pct(times * 1e6, 50)
    out["plant_step_us_p99"] = _pct(times * 1e6, 99)
    out["plant_realtime_factor"] = float(scen.dt / np.mean(times))
    out["physics_substeps"] = int(sub)
    out["dt"] = scen.dt
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out["machine"] = {"cpus": os.cpu_count(), "load_average_1min": load}
    return out
