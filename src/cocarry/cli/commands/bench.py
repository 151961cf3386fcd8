"""``cocarry bench``: per-cycle latency of the controller and real-time factor of the loop.

Runs the demo scenario (``thesis-ch6``) through the full loop (``--repeat`` times; the compiled
loop when the scenario is covered, and the Python reference loop), then the simulated robot and
the bare MuJoCo plant alone as references. ``--json`` writes ``control_step_us_p50``,
``control_step_us_p99``, ``realtime_factor``, ``plant_step_us_p50`` (and more).
"""

from __future__ import annotations

NAME = "bench"
HELP = "time the 500 Hz controller and the simulation (real-time factor, plant reference)"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--json", default=None, help="write the numbers to this JSON file")
    parser.add_argument("--scenario", default="thesis-ch6",
                        help="shipped scenario name or TOML file (default: thesis-ch6)")
    from ...system.cli_support import add_engine_argument

    add_engine_argument(parser, "loop whose numbers are the headline (default auto: compiled "
                                "when the scenario is covered); the Python loop is always timed "
                                "too")
    parser.add_argument("--repeat", type=int, default=3,
                        help="full-loop runs per engine (median real-time factor; default 3)")


def run(args) -> int:
    from ...system.bench import bench
    from ...system.cli_support import resolve_scenario
    from .._common import write_json

    res = bench(resolve_scenario(args.scenario), engine=args.engine, repeat=args.repeat)
    print(f"bench: {res['scenario']} (load average {res['machine']['load_average_1min']:.2f} "
          f"on {res['machine']['cpus']} CPUs)")
    py = res["python_loop"]
    rtfs = ", ".join(f"{v:.0f}" for v in res["realtime_factor_runs"])
    print(f"  {res['engine']} loop ({res['cycles_per_run']} cycles per run)")
    print(f"    controller step   p50 {res['control_step_us_p50']:7.1f} µs   p99 "
          f"{res['control_step_us_p99']:7.1f} µs   max {res['control_step_us_max']:7.1f} µs")
    print(f"    real-time factor  {res['realtime_factor']:.1f} (median of runs: {rtfs})")
    if res["engine"] != "python":
        print("  python reference loop")
        print(f"    controller step   p50 {py['control_step_us_p50']:7.1f} µs   p99 "
              f"{py['control_step_us_p99']:7.1f} µs   max {py['control_step_us_max']:7.1f} µs")
        print(f"    real-time factor  {py['realtime_factor']:.1f}")
    r = res["replay"]
    print(f"    python controller replayed, CPU time p50 {r['cpu_us_p50']:7.1f} µs   p99 "
          f"{r['cpu_us_p99']:7.1f} µs   (wall p50 {r['wall_us_p50']:.1f}, p99 "
          f"{r['wall_us_p99']:.1f}: the rest is time given to other processes)")
    c = res["components_us_p50"]
    print(f"    of which (p50)    predictor {c['predictor']:.1f} µs, estimator "
          f"{c['estimator']:.1f} µs, admittance+tank+limits {c['admittance']:.1f} µs")
    print(f"  sim robot (IK+PD+physics) per cycle  p50 {res['backend_step_us_p50']:.1f} µs")
    print(f"  bare plant ({res['physics_substeps']} x mj_step) per cycle  p50 "
          f"{res['plant_step_us_p50']:.1f} µs  (real-time factor "
          f"{res['plant_realtime_factor']:.0f})")
    if args.json:
        write_json(args.json, res)
        print(f"  wrote {args.json}")
    return 0
