"""Jitter of the 2 ms control period on this machine (docs/real_robot.md, "Timing").

Measures the period error ``|period - 2 ms|`` (p50, p99, max) and the overruns of

* ``timer-sleep``: :class:`cocarry.robot.rtde_timing.PeriodTimer` with sleeping only (spin = 0);
* ``timer-spin``: the same with the last 0.5 ms busy-waited (what ur_rtde's waitPeriod does and
  what ``cocarry run --dry-run`` uses);
* ``loop-fake``: the full real-robot loop — :class:`RtdeBackend` (safety checks, clamping,
  rotation-vector conversions) with a trivial hold pipeline — against the test fake of the RTDE
  interfaces in real-time mode (tests/rtde/fake_rtde.py; its waitPeriod sleeps and spins like
  ur_rtde's).

Run it on an otherwise idle machine: other processes competing for the cores show up directly
as multi-millisecond sleep overshoots.

It cannot measure the real network + controller path (needs a robot).

    PYTHONPATH=src python benchmarks/bench_rtde_timing.py --seconds 5 [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests" / "rtde"))

from cocarry.robot.rtde_timing import CycleStats, PeriodTimer  # noqa: E402

DT = 0.002


def bench_timer(seconds: float, spin: float) -> dict:
    timer = PeriodTimer(DT, spin=spin)
    stats = CycleStats(DT)
    n = int(seconds / DT)
    t_prev = time.perf_counter()
    t0 = timer.init_period()
    for _ in range(n):
        t_work = time.perf_counter()
        timer.wait_period(t0)
        t0 = timer.init_period()
        now = time.perf_counter()
        stats.add(now - t_prev, t_work - t_prev)
        t_prev = now
    return _summary(stats)


def bench_loop(seconds: float) -> dict:
    from fake_rtde import FakeRobot, fake_backend

    from cocarry.robot.rtde_safety import SafetyLimits

    robot = FakeRobot(realtime=True)
    # the overrun rules are relaxed so that the benchmark measures instead of stopping; the
    # count of cycles that would have tripped the default 20 ms rule is reported
    backend = fake_backend(robot, SafetyLimits(max_cycle_time=10.0,
                                               max_consecutive_overruns=10**9))
    n = int(seconds / DT)
    with backend:
        s = backend.start()
        p, q = s.tcp_position.copy(), s.tcp_quat.copy()
        for _ in range(n):
            s = backend.read()
            backend.command_pose(p, q)
            backend.wait_period()
    return _summary(backend.stats)


def _summary(stats: CycleStats) -> dict:
    out = stats.summary()
    out["n_periods_over_20ms"] = int(np.sum(stats.periods > 0.02))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="duration of each case")
    ap.add_argument("--out", help="write the results as JSON")
    args = ap.parse_args()
    results = {
        "timer-sleep": bench_timer(args.seconds, spin=0.0),
        "timer-spin": bench_timer(args.seconds, spin=0.0005),
        "loop-fake": bench_loop(args.seconds),
    }
    print(f"{'case':12s} {'cycles':>7s} {'overruns':>8s} {'p50 err':>9s} {'p99 err':>9s} "
          f"{'max err':>9s} {'work p99':>9s} {'>20ms':>6s}")
    for name, r in results.items():
        print(f"{name:12s} {r['n_cycles']:7d} {r['n_overruns']:8d} "
              f"{r['period_error_p50_s'] * 1e6:7.1f}us {r['period_error_p99_s'] * 1e6:7.1f}us "
              f"{r['period_error_max_s'] * 1e6:7.1f}us {r['work_p99_s'] * 1e6:7.1f}us "
              f"{r['n_periods_over_20ms']:6d}")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
