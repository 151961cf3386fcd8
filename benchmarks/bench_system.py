"""Benchmark of the co-carrying loop (same numbers as ``cocarry bench``), for several scenarios.

    PYTHONPATH=src python benchmarks/bench_system.py [--json FILE] [--parts] [SCENARIO ...]

Default scenarios: ``thesis-ch6`` (the demo) and ``push-and-stop`` (no predictor, constant
impedance: the pipeline's floor). Prints one line per scenario; ``--json`` writes all results.
Wall-clock numbers depend on the machine and its load (recorded in the output).
Each scenario is timed in the loop ``run_scenario`` uses (compiled when the scenario is
covered) and in the Python reference loop. ``--parts`` also prints the Python loop's thread
CPU time per cycle split into backend read, pipeline, IK (``command_pose``), PD + human +
physics (``wait_period``) and logging: why the Python loop cannot reach a real-time factor of
50 (and the compiled loop was written).
"""

from __future__ import annotations

import argparse
import json
import sys


def loop_parts(scen) -> dict:
    """Median thread CPU time [µs] of each part of one loop cycle, and the mean total."""
    import time

    import numpy as np

    from cocarry.system import CycleRecorder, attach_human, build_run

    model, backend, pipeline, n = build_run(scen)
    human = attach_human(scen, model, backend, n)
    pipeline.reset(backend.start())
    rec = CycleRecorder(n)
    t = np.zeros((n, 5))
    tt = time.thread_time_ns
    for k in range(n):
        a = tt()
        st = backend.read()
        b = tt()
        out = pipeline.step(st)
        c = tt()
        backend.command_pose(out.p_c, out.q_c)
        d = tt()
        backend.wait_period()
        e = tt()
        rec.controller(k, st, out, 0.0)
        rec.world(k, pipeline, backend, human)
        t[k] = [b - a, c - b, d - c, e - d, tt() - e]
    t /= 1e3
    names = ("read", "pipeline", "ik", "pd_human_physics", "log")
    med = np.median(t, axis=0)
    total = float(t.sum(axis=1).mean())
    out = {**{f"{k}_us_p50": float(v) for k, v in zip(names, med, strict=True)},
           "cycle_cpu_us_mean": total, "realtime_factor_cpu": scen.dt * 1e6 / total}
    if scen["predictor"]["name"] == "arx-thesis":
        # conditioning of the thesis ARX's least squares on this closed-loop run (why the refit
        # stays a QR and is not replaced by accumulated normal equations, cond^2)
        from cocarry.intention.arx import _regressors

        x, f = rec.log["tcp"], rec.log["force"]
        conds = [float(np.linalg.cond(_regressors(x[k - 500:k, i], f[k - 500:k, i], 5, 1, 1)[0]))
                 for k in range(1000, n + 1, 500) for i in range(3)]
        out["arx_log10_cond_min_max"] = [float(np.log10(min(conds))), float(np.log10(max(conds)))]
    return out


def main(argv=None) -> int:
    from cocarry.system import builtin_scenario, load_scenario
    from cocarry.system.bench import bench

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["thesis-ch6", "push-and-stop"])
    ap.add_argument("--json", default=None)
    ap.add_argument("--parts", action="store_true", help="per-part CPU time of the loop")
    args = ap.parse_args(argv)
    out = {}
    for name in args.scenarios:
        scen = load_scenario(name) if name.endswith(".toml") else builtin_scenario(name)
        r = bench(scen)
        out[name] = r
        c = r["components_us_p50"]
        py = r["python_loop"]
        print(f"{name:16s} {r['engine']} loop: controller p50 {r['control_step_us_p50']:6.1f} µs"
              f"  p99 {r['control_step_us_p99']:6.1f} µs  RTF {r['realtime_factor']:5.1f} (runs "
              + ", ".join(f"{v:.0f}" for v in r["realtime_factor_runs"]) + f")  plant "
              f"{r['plant_step_us_p50']:.1f} µs (RTF {r['plant_realtime_factor']:.0f})  load "
              f"{r['machine']['load_average_1min']:.2f}")
        print(f"{'':16s} python loop: controller p50 {py['control_step_us_p50']:6.1f} µs  p99 "
              f"{py['control_step_us_p99']:6.1f} µs  RTF {py['realtime_factor']:5.1f}  "
              f"(predictor {c['predictor']:.0f}, estimator {c['estimator']:.0f}, admittance "
              f"{c['admittance']:.0f} µs; sim robot {r['backend_step_us_p50']:.0f} µs)")
        print(f"{'':16s} python controller replayed, thread CPU time p50 "
              f"{r['python_replay_cpu_us_p50']:.1f} µs  p99 {r['python_replay_cpu_us_p99']:.1f} µs")
        if args.parts:
            p = loop_parts(scen)
            if scen["estimator"]["name"] != "constant":
                # ablation: the same inputs through the pipeline with a constant impedance
                from cocarry.system import run_scenario
                from cocarry.system.bench import _replay_cpu

                log = run_scenario(scen, engine="python").log
                abl = _replay_cpu(scen.replace(estimator={"name": "constant", "settings": {}}),
                                  log)
                p["replay_cpu_without_estimator"] = abl
                print(f"{'':16s} replayed with the estimator replaced by constants: CPU p50 "
                      f"{abl['cpu_us_p50']:.1f} µs  p99 {abl['cpu_us_p99']:.1f} µs")
            r["loop_parts"] = p
            print(f"{'':16s} loop CPU per cycle (p50): read {p['read_us_p50']:.0f}, pipeline "
                  f"{p['pipeline_us_p50']:.0f}, IK {p['ik_us_p50']:.0f}, PD+human+physics "
                  f"{p['pd_human_physics_us_p50']:.0f}, log {p['log_us_p50']:.0f} µs; mean "
                  f"{p['cycle_cpu_us_mean']:.0f} µs -> real-time factor "
                  f"{p['realtime_factor_cpu']:.1f} on CPU time")
            if "arx_log10_cond_min_max" in p:
                lo, hi = p["arx_log10_cond_min_max"]
                print(f"{'':16s} thesis-ARX regressors (500-sample windows of this run): "
                      f"condition number 1e{lo:.1f} .. 1e{hi:.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
