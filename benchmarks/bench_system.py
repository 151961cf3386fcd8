"""Benchmark of the co-carrying loop (same numbers as ``cocarry bench``), for several scenarios.

    PYTHONPATH=src python benchmarks/bench_system.py [--json FILE] [SCENARIO ...]

Default scenarios: ``thesis-ch6`` (the demo) and ``push-and-stop`` (no predictor, constant
impedance: the pipeline's floor). Prints one line per scenario; ``--json`` writes all results.
Wall-clock numbers depend on the machine and its load (recorded in the output).
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv=None) -> int:
    from cocarry.system import builtin_scenario, load_scenario
    from cocarry.system.bench import bench

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["thesis-ch6", "push-and-stop"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    out = {}
    for name in args.scenarios:
        scen = load_scenario(name) if name.endswith(".toml") else builtin_scenario(name)
        r = bench(scen)
        out[name] = r
        c = r["components_us_p50"]
        print(f"{name:16s} controller p50 {r['control_step_us_p50']:7.1f} µs  p99 "
              f"{r['control_step_us_p99']:7.1f} µs  (predictor {c['predictor']:.0f}, estimator "
              f"{c['estimator']:.0f}, admittance {c['admittance']:.0f})  loop RTF "
              f"{r['realtime_factor']:5.1f}  robot {r['backend_step_us_p50']:.0f} µs  plant "
              f"{r['plant_step_us_p50']:.1f} µs (RTF {r['plant_realtime_factor']:.0f})  load "
              f"{r['machine']['load_average_1min']:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
