"""Per-sample cost of every intention predictor, and arx-online's cost vs history length.

Run: ``OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/bench_predictors.py``

1. µs per ``step`` (input checks included) at 500 Hz on mjt4 (5 kg force + sensor noise) for
   H = 10 and 50, every method: mean and worst sample (best of 3 repeats over the whole
   trajectory).
2. ``arx-online``: µs per step (fastest of 5 blocks of 200 steps) after 1e3 and after 1e5
   samples of history — O(1) per sample means both numbers agree.
BLAS is pinned to one thread (multi-threaded BLAS makes tiny matrix operations 10–100× slower
on a shared 2-core machine).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from cocarry.intention import METHODS, make_predictor  # noqa: E402
from cocarry.trajectories import SensorNoise, thesis_trajectory  # noqa: E402


def per_step_us(pred, pos, frc) -> tuple[float, float]:
    """Mean and maximum µs per ``step`` over the trajectory (the maximum is what must fit in
    a 2 ms cycle: predictors that refit pay for it in one sample)."""
    pred.reset(pos[0])
    step = pred.step
    perf = time.perf_counter
    ts = np.empty(len(pos))
    for k in range(len(pos)):
        t0 = perf()
        step(pos[k], frc[k])
        ts[k] = perf() - t0
    return 1e6 * float(ts.mean()), 1e6 * float(ts.max())


def main() -> None:
    tr = thesis_trajectory("mjt4", mass=5.0)
    pos, frc = tr.position, SensorNoise(seed=0).apply(tr.force)
    print(f"per-sample cost on mjt4 ({len(pos)} samples, 500 Hz) [µs/sample]: mean (worst "
          "sample), best of 3 runs")
    print(f"{'method':12s} {'H=10':>16s} {'H=50':>16s}")
    for m in METHODS:
        row = []
        for H in (10, 50):
            runs = [per_step_us(make_predictor(m, H), pos, frc) for _ in range(3)]
            row.append((min(r[0] for r in runs), min(r[1] for r in runs)))
        print(f"{m:12s} " + " ".join(f"{a:7.1f} ({b:6.0f})" for a, b in row))

    # arx-online vs history length: a 1e5-sample excitation (repeated trajectory + noise)
    reps = int(np.ceil(102_000 / len(pos)))
    long_pos = np.vstack([pos] * reps)[:102_000]
    long_frc = SensorNoise(seed=1).apply(np.vstack([tr.force] * reps)[:102_000])
    p = make_predictor("arx-online", 50)
    p.reset(long_pos[0])

    def block_us(start: int) -> float:
        """Fastest of 5 blocks of 200 steps from ``start`` (robust to other load)."""
        best = np.inf
        for j in range(5):
            s = start + 200 * j
            t0 = time.perf_counter()
            for k in range(s, s + 200):
                p.step(long_pos[k], long_frc[k])
            best = min(best, (time.perf_counter() - t0) / 200)
        return 1e6 * best

    for k in range(1_000):
        p.step(long_pos[k], long_frc[k])
    early = block_us(1_000)
    for k in range(2_000, 100_000):
        p.step(long_pos[k], long_frc[k])
    late = block_us(100_000)
    print(f"arx-online H=50: {early:.1f} µs/step after 1e3 samples, {late:.1f} µs/step after "
          f"1e5 samples (ratio {late / early:.2f}); state size {p.theta.size + p.P.size} floats")


if __name__ == "__main__":
    main()
