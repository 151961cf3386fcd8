"""``cocarry bench``: per-cycle latency of the controller and real-time factor of the loop.

Runs a scenario (default: the demo, ``thesis-ch6``) through the full loop ``--repeat`` times,
then the controller called from Python once per cycle (as on the real robot), the simulated
robot and the bare MuJoCo plant alone as references. ``--all`` instead runs every shipped
scenario through the loop and prints one line each. ``--json`` writes the numbers
(``control_step_us_p50``, ``control_step_us_p99``, ``realtime_factor``, ``plant_step_us_p50``,
and more, and ``overrides``). ``--set table.key=value`` (repeatable) changes a scenario key of
the benched scenario, with ``--all`` of every shipped scenario (a key that does not fit one of
them is an error naming it).
"""

from __future__ import annotations

NAME = "bench"
HELP = "time the 500 Hz controller and the simulation (real-time factor, plant reference)"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--json", default=None, help="write the numbers to this JSON file")
    parser.add_argument("--scenario", default="thesis-ch6",
                        help="shipped scenario name or TOML file (default: thesis-ch6)")
    parser.add_argument("--all", action="store_true",
                        help="every shipped scenario through the loop (one line each)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="full-loop runs per scenario (median real-time factor; default 3)")
    from ...system.cli_support import SET_HELP, add_set_argument

    add_set_argument(parser, SET_HELP + "; with --all applied to every shipped scenario")


def _set_text(ov: dict) -> str:
    return "--set " + " ".join(f"{k}={v!r}" for k, v in ov.items())


def _bench_all(args) -> int:
    import os

    from ...system import builtin_names, builtin_scenario
    from ...system.bench import bench_loop
    from ...system.cli_support import apply_set, set_overrides
    from .._common import write_json

    # every scenario with the overrides first: a key that does not fit one fails before timing
    scens = {name: apply_set(builtin_scenario(name), args) for name in builtin_names()}
    ov = set_overrides(args)

    print(f"bench: every shipped scenario, {args.repeat} runs each (load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)"
          + (f", with {_set_text(ov)}" if ov else ""))
    print(f"  {'scenario':22s} {'RTF':>6s} {'ctrl p50':>9s} {'ctrl p99':>9s} "
          f"{'max TCP speed':>14s}  stable")
    rows = {}
    for name, scen in scens.items():
        r = bench_loop(scen, args.repeat)
        r.pop("log")
        r["overrides"] = ov
        rows[name] = r
        speed = f"{r['max_tcp_speed']:.3f}/{r['tcp_speed_limit']:g}"
        print(f"  {name:22s} {r['realtime_factor']:6.1f} {r['control_step_us_p50']:7.1f}µs "
              f"{r['control_step_us_p99']:7.1f}µs {speed:>10s} m/s  {r['stable']}")
    if args.json:
        write_json(args.json, rows)
        print(f"  wrote {args.json}")
    return 0


def run(args) -> int:
    from ...outputs import check_writable
    from ...system.bench import bench
    from ...system.cli_support import apply_set, resolve_scenario, set_overrides
    from .._common import write_json

    if args.repeat < 1:
        raise ValueError(f"--repeat: must be >= 1, got {args.repeat}")
    if args.json:
        check_writable(args.json)
    if args.all:
        return _bench_all(args)
    ov = set_overrides(args)
    res = bench(apply_set(resolve_scenario(args.scenario), args), repeat=args.repeat)
    res["overrides"] = ov
    print(f"bench: {res['scenario']} (load average {res['machine']['load_average_1min']:.2f} "
          f"on {res['machine']['cpus']} CPUs)" + (f", with {_set_text(ov)}" if ov else ""))
    rtfs = ", ".join(f"{v:.0f}" for v in res["realtime_factor_runs"])
    print(f"  loop ({res['cycles_per_run']} cycles per run)")
    print(f"    controller step   p50 {res['control_step_us_p50']:7.1f} µs   p99 "
          f"{res['control_step_us_p99']:7.1f} µs   max {res['control_step_us_max']:7.1f} µs")
    print(f"    real-time factor  {res['realtime_factor']:.1f} (runs: {rtfs})")
    r = res["python_call"]
    print(f"  controller called from Python per cycle (as on the robot): CPU p50 "
          f"{r['cpu_us_p50']:.1f} µs, p99 {r['cpu_us_p99']:.1f} µs (wall p50 "
          f"{r['wall_us_p50']:.1f}, p99 {r['wall_us_p99']:.1f})")
    print(f"  sim robot (IK+PD+physics) per cycle  p50 {res['backend_step_us_p50']:.1f} µs")
    print(f"  bare plant ({res['physics_substeps']} x mj_step) per cycle  p50 "
          f"{res['plant_step_us_p50']:.1f} µs  (real-time factor "
          f"{res['plant_realtime_factor']:.0f})")
    if args.json:
        write_json(args.json, res)
        print(f"  wrote {args.json}")
    return 0
