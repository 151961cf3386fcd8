"""Timing of the 500 Hz loop: the controller, the simulated robot and the bare plant.

:func:`bench` runs a scenario (default: the demo, ``thesis-ch6``) through the full loop and times

* the controller step (:meth:`Pipeline.step`, per cycle: p50 / p99 / max),
* the whole loop's real-time factor (simulated / wall time, logging included),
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


def bench(scenario=None, *, plant_cycles: int = 2000) -> dict:
    """Run the benchmark; returns the dict written by ``cocarry bench --json``."""
    import mujoco

    from .builtin import builtin_scenario
    from .runner import build_run, run_scenario

    scen = scenario if scenario is not None else builtin_scenario("thesis-ch6")
    res = run_scenario(scen)
    us = res.log["ctrl_us"]
    out = {
        "scenario": scen.name,
        "control_step_us_p50": _pct(us, 50),
        "control_step_us_p99": _pct(us, 99),
        "control_step_us_max": float(np.max(us)),
        "realtime_factor": res.metrics["realtime_factor"],
        "stable": res.metrics["stable"],
    }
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
