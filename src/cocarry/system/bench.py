"""Timing of the 500 Hz loop: the controller, the simulated robot and the bare plant.

:func:`bench` runs a scenario (default: the demo, ``thesis-ch6``) through the full loop and times

* the controller step per cycle (p50 / p99 / max) and the whole loop's real-time factor
  (simulated / wall time, logging included; median of ``repeat`` runs), for the loop
  ``run_scenario`` would use (compiled when the scenario is covered) and for the Python
  reference loop (:meth:`Pipeline.step` per cycle),
* the sim backend alone (IK + joint PD + gravity + physics for one control period),
* the bare plant (``substeps`` × ``mj_step`` per control period, constant torques) as the
  reference of what the physics costs by itself.

Wall-clock numbers depend on the machine and on its load; the JSON records both.
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["bench"]


def _pct(a, q):
    return float(np.percentile(np.asarray(a), q))


def _components(scen, log, n: int = 1500) -> dict:
    """p50 time of each part of the controller on the run's own logged inputs [µs]."""
    from .components import make_estimator_or_constant, make_predictor_or_none
    from .pipeline import Pipeline

    x, f = log["tcp"], log["force"]
    n = min(n, len(x))
    perf = time.perf_counter
    out = {}
    p, e = scen["predictor"], scen["estimator"]
    pred = make_predictor_or_none(p["name"], p["horizon"], scen.dt, p["settings"],
                                  scenario=scen)
    est = make_estimator_or_constant(e["name"], scen.dt, e["settings"])
    ctrl = Pipeline(scen).ctrl
    q = log["tcp_quat"][0]
    for name, obj in (("predictor", pred), ("estimator", est)):
        if obj is None:
            out[name] = 0.0
            continue
        obj.reset(x[0]) if name == "predictor" else obj.reset()
        ts = np.empty(n)
        for k in range(n):
            t0 = perf()
            obj.step(x[k], f[k])
            ts[k] = perf() - t0
        out[name] = _pct(ts * 1e6, 50)
    ctrl.reset(x[0], q, x[0], q)
    ts = np.empty(n)
    tq = np.zeros(3)
    for k in range(n):
        t0 = perf()
        ctrl.step(f[k], tq, x[k], q)
        ts[k] = perf() - t0
    out["admittance"] = _pct(ts * 1e6, 50)
    return out


def _replay_cpu(scen, log) -> dict:
    """Replay the run's measured states through a fresh :class:`Pipeline` (same inputs, so the
    same outputs) and time each step in wall-clock and in this thread's CPU time [µs]. The CPU
    time leaves out the time the operating system gave to other processes (on a shared machine
    a preempted cycle shows up as a multi-millisecond wall-clock step)."""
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
    with no_cyclic_gc():    # as in the run loop (runner.run_scenario)
        for k, st in enumerate(states):
            c0, w0 = tt(), perf()
            pipe.step(st)
            w1, c1 = perf(), tt()
            wall[k], cpu[k] = w1 - w0, c1 - c0
    wall, cpu = wall / 1e3, cpu / 1e3
    return {"wall_us_p50": _pct(wall, 50), "wall_us_p99": _pct(wall, 99),
            "cpu_us_p50": _pct(cpu, 50), "cpu_us_p99": _pct(cpu, 99)}


def _loop_runs(scen, engine: str, repeat: int) -> dict:
    """``repeat`` full-loop runs of ``scen`` with ``engine``: median real-time factor and the
    controller-step percentiles over all cycles of all runs."""
    from .runner import run_scenario

    runs = [run_scenario(scen, engine=engine) for _ in range(max(1, int(repeat)))]
    us = np.concatenate([r.log["ctrl_us"] for r in runs])
    rtf = [r.metrics["realtime_factor"] for r in runs]
    return {
        "engine": runs[0].metrics["engine"],
        "control_step_us_p50": _pct(us, 50),
        "control_step_us_p99": _pct(us, 99),
        "control_step_us_max": float(np.max(us)),
        "realtime_factor": float(np.median(rtf)),
        "realtime_factor_runs": [float(v) for v in rtf],
        "stable": all(r.metrics["stable"] for r in runs),
        "cycles_per_run": int(len(runs[0].log["t"])),
        "log": runs[0].log,
    }


def bench(scenario=None, *, plant_cycles: int = 2000, engine: str = "auto",
          repeat: int = 3) -> dict:
    """Run the benchmark; returns the dict written by ``cocarry bench --json``.

    The headline keys (``control_step_us_*``, ``realtime_factor``) are those of ``engine``
    (``auto``: the compiled loop when the scenario is covered, see
    :func:`cocarry.system.runner.run_scenario`); ``python_loop`` has the Python reference
    loop's numbers in any case, and ``components_us_p50`` / ``replay`` time the Python
    pipeline's parts on the run's own inputs."""
    import mujoco

    from .builtin import builtin_scenario
    from .runner import build_run

    scen = scenario if scenario is not None else builtin_scenario("thesis-ch6")
    head = _loop_runs(scen, engine, repeat)
    py = head if head["engine"] == "python" else _loop_runs(scen, "python", repeat)
    res_log = py.pop("log")
    head.pop("log", None)
    out = {
        "scenario": scen.name,
        "engine": head["engine"],
        "control_step_us_p50": head["control_step_us_p50"],
        "control_step_us_p99": head["control_step_us_p99"],
        "control_step_us_max": head["control_step_us_max"],
        "realtime_factor": head["realtime_factor"],
        "realtime_factor_runs": head["realtime_factor_runs"],
        "stable": head["stable"],
        "cycles_per_run": head["cycles_per_run"],
        "python_loop": {k: v for k, v in py.items() if k != "engine"},
    }
    out["components_us_p50"] = _components(scen, res_log)
    rp = _replay_cpu(scen, res_log)
    out["replay"] = rp
    out["python_replay_cpu_us_p50"] = rp["cpu_us_p50"]
    out["python_replay_cpu_us_p99"] = rp["cpu_us_p99"]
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
