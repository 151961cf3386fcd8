"""``cocarry bench``: per-cycle latency of the controller and real-time factor of the loop.

Runs the demo scenario (``thesis-ch6``) once through the full loop, then the simulated robot and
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


def run(args) -> int:
    from ...system.bench import bench
    from ...system.cli_support import resolve_scenario
    from .._common import write_json

    res = bench(resolve_scenario(args.scenario))
    print(f"bench: {res['scenario']} (load average {res['machine']['load_average_1min']:.2f} "
          f"on {res['machine']['cpus']} CPUs)")
    print(f"  controller step     p50 {res['control_step_us_p50']:7.1f} µs   p99 "
          f"{res['control_step_us_p99']:7.1f} µs   max {res['control_step_us_max']:7.1f} µs")
    r = res["replay"]
    print(f"    replayed, CPU time p50 {r['cpu_us_p50']:7.1f} µs   p99 {r['cpu_us_p99']:7.1f} µs"
          f"   (wall p50 {r['wall_us_p50']:.1f}, p99 {r['wall_us_p99']:.1f}: the rest is "
          "time given to other processes)")
    c = res["components_us_p50"]
    print(f"    of which (p50)    predictor {c['predictor']:.1f} µs, estimator "
          f"{c['estimator']:.1f} µs, admittance+tank+limits {c['admittance']:.1f} µs")
    print(f"  full loop           real-time factor {res['realtime_factor']:.1f}")
    print(f"  sim robot (IK+PD+physics) per cycle  p50 {res['backend_step_us_p50']:.1f} µs")
    print(f"  bare plant ({res['physics_substeps']} x mj_step) per cycle  p50 "
          f"{res['plant_step_us_p50']:.1f} µs  (real-time factor "
          f"{res['plant_realtime_factor']:.0f})")
    if args.json:
        write_json(args.json, res)
        print(f"  wrote {args.json}")
    return 0
