"""How fast a population study runs, and where each run's time goes.

Run: ``PYTHONPATH=src python benchmarks/bench_study.py [--spec studies/population_1000.toml]
[--profile 20] [--full] [--workers 2]``

1. ``--profile N``: the first N runs of the study in this process (after one warm-up run),
   each timed as a whole (:func:`cocarry.system.study.run_task`: apply the sample's keys,
   validate, build the scene/backend/human/pipeline, the compiled loop, metrics) and split into
   the compiled loop's wall time (``metrics.json``'s ``wall_time``) and the rest (per-run
   setup); a full ``gc.collect()`` of the process's heap vs one with the heap frozen (the
   per-run collection the study avoids), the loop in one call vs 50 progress chunks; then
   cProfile's top entries over the same runs.
2. ``--full``: the whole study with ``--workers`` local processes into a temporary folder:
   wall time, runs/s, the CPU seconds of the workers per run (what a run costs independently of
   the other users of a shared machine) and the projection ``runs x CPU s per run / workers``
   for an idle machine; the 1-, 5- and 15-minute load averages before and after.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import resource
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def profile(spec, n: int) -> None:
    from cocarry.system.study import run_task

    base = spec.base_scenario().to_dict()
    tasks = spec.tasks()
    run_task(base, tasks[0])                    # compile / load the cache
    tot, loop = [], []
    for t in tasks[:n]:
        t0 = time.perf_counter()
        row = run_task(base, t)
        tot.append(time.perf_counter() - t0)
        loop.append(row["wall_time"] or 0.0)
    import numpy as np

    tot, loop = np.array(tot), np.array(loop)
    sim = spec.duration or 0.0
    print(f"per run over {n} runs ({sim:g} s simulated each): total {1e3 * tot.mean():.0f} ms "
          f"(median {1e3 * np.median(tot):.0f}), compiled loop {1e3 * loop.mean():.0f} ms "
          f"({sim / loop.mean():.0f}x real time), setup + metrics {1e3 * (tot - loop).mean():.0f} "
          f"ms ({100 * (tot - loop).sum() / tot.sum():.0f} %)")
    # the two per-run costs the study avoids: a full collection of this process's heap (what
    # run_scenario's gc.collect() paid before run_task froze the pre-run heap) and a loop run in
    # 50 progress chunks instead of one call
    import gc

    from cocarry.system.overrides import apply_overrides
    from cocarry.system.runner import run_scenario
    from cocarry.system.scenario import scenario_from_dict

    t0 = time.perf_counter()
    gc.collect()
    full_gc = time.perf_counter() - t0
    gc.freeze()
    t0 = time.perf_counter()
    gc.collect()
    frozen_gc = time.perf_counter() - t0
    gc.unfreeze()
    scen = apply_overrides(scenario_from_dict(base), tasks[0].overrides)
    one, chunked = [], []
    for _ in range(3):
        one.append(run_scenario(scen).metrics["wall_time"])
        chunked.append(run_scenario(scen, progress=lambda f: None).metrics["wall_time"])
    print(f"gc.collect() of this process's heap: {1e3 * full_gc:.0f} ms; with the heap frozen: "
          f"{1e3 * frozen_gc:.1f} ms")
    print(f"loop of run 0 in one call: {1e3 * min(one):.0f} ms, in 50 progress chunks: "
          f"{1e3 * min(chunked):.0f} ms (best of 3)")
    pr = cProfile.Profile()
    pr.enable()
    for t in tasks[:n]:
        run_task(base, t)
    pr.disable()
    s = io.StringIO()
    st = pstats.Stats(pr, stream=s)
    st.sort_stats("cumulative").print_stats(25)
    print("cProfile (cumulative, includes the loop: core/driver.py run_cycles):")
    print("\n".join(s.getvalue().splitlines()[6:40]))


def full(spec, workers: int) -> None:
    from cocarry.system.study import run_study

    la0 = os.getloadavg()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    s0 = resource.getrusage(resource.RUSAGE_SELF)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_study(spec, Path(d) / "out", workers=workers, progress=True, report=False)
        wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    s1 = resource.getrusage(resource.RUSAGE_SELF)
    la1 = os.getloadavg()
    cpu = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime
           + s1.ru_utime + s1.ru_stime - s0.ru_utime - s0.ru_stime)
    n = len(res.rows)
    failed = sum(bool(r["failed"]) for r in res.rows)
    print(f"{spec.name}: {n} runs x {spec.duration:g} s on {workers} workers in {wall:.1f} s "
          f"({n / wall:.2f} runs/s, {n * spec.duration / wall:.0f} simulated s per s); "
          f"{failed} failed")
    print(f"  CPU {cpu:.1f} s = {cpu / n:.3f} s per run; on {workers} idle cores: "
          f"{cpu / workers:.0f} s ({cpu / workers / 60:.1f} min)")
    print(f"  load average before {la0[0]:.2f} {la0[1]:.2f} {la0[2]:.2f}, after "
          f"{la1[0]:.2f} {la1[1]:.2f} {la1[2]:.2f} (2 cores)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(REPO / "studies" / "population_1000.toml"))
    ap.add_argument("--profile", type=int, default=20, help="runs to profile (0: none)")
    ap.add_argument("--full", action="store_true", help="run the whole study")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    from cocarry.system.study import load_study

    spec = load_study(args.spec)
    if args.profile:
        profile(spec, args.profile)
    if args.full:
        full(spec, args.workers)


if __name__ == "__main__":
    main()
