"""Cost of looking at a run: the Rerun recording (``--rerun``) and the demo's animation GIF.

Run: ``PYTHONPATH=src MUJOCO_GL=egl python benchmarks/bench_view.py [--scenario S] [--repeat N]
[--no-rerun] [--no-render]``

Simulates the scenario once (the compiled 500 Hz loop; its wall time is the run's
``metrics.wall_time``), then times :func:`cocarry.system.rerun_log.log_run` writing the
recording to a temporary file (median and min of ``--repeat``; the first call also loads
Rerun's MJCF parser) and :func:`cocarry.system.render.render_animation` writing the GIF; prints
the times, the ratios to the loop's wall time and to the simulated (= real-robot) duration, and
the file sizes. ``--no-rerun`` runs against a checkout without Rerun support (e.g. to time the
animation of an older version: ``PYTHONPATH=<old>/src python benchmarks/bench_view.py
--no-rerun``). The machine is shared: wall times include preemption.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="thesis-ch6")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-rerun", action="store_true")
    ap.add_argument("--no-render", action="store_true")
    a = ap.parse_args(argv)

    from cocarry.system import builtin_scenario, run_scenario

    scen = builtin_scenario(a.scenario)
    run_scenario(scen)                                   # load the compiled kernels
    res = run_scenario(scen)
    loop = res.metrics["wall_time"]
    sim = res.metrics["simulated_time"]
    n = len(res.log["t"])
    print(f"{a.scenario}: {n} samples, {sim:.1f} s simulated; compiled loop wall "
          f"{loop * 1e3:.0f} ms")
    with tempfile.TemporaryDirectory() as d:
        if not a.no_rerun:
            from cocarry.system.rerun_log import log_run

            times = []
            for i in range(max(1, a.repeat)):
                info = log_run(res.log, scen, path=Path(d) / f"r{i}.rrd", name=scen.name)
                times.append(info["seconds"])
            med, lo = float(np.median(times)), float(min(times))
            size = (Path(d) / "r0.rrd").stat().st_size
            print(f"rerun log_run: median {med * 1e3:.0f} ms, min {lo * 1e3:.0f} ms "
                  f"(first {times[0] * 1e3:.0f} ms) = {100 * med / loop:.0f} % of the loop's wall "
                  f"time, {100 * med / sim:.1f} % of the run's real-time duration; "
                  f"{size / 1e6:.1f} MB, {len(info['entities'])} entities, scene every "
                  f"{info['scene_every']}")
        if not a.no_render:
            from cocarry.system.render import render_animation

            t0 = time.perf_counter()
            msg = render_animation(res, Path(d) / "a.gif")
            dt = time.perf_counter() - t0
            size = (Path(d) / "a.gif").stat().st_size if (Path(d) / "a.gif").exists() else 0
            print(f"animation: {dt:.1f} s, {size / 1e6:.1f} MB ({msg})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
