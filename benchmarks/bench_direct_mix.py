"""Per-sample cost of ``direct`` and ``mix`` in the compiled core, and its flatness in the
history length (issue 15: <= 20 µs per sample, flat).

Run: ``OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/bench_direct_mix.py``

1. µs per sample at 500 Hz on mjt4 (5 kg force + sensor noise, 6501 samples) for H = 10 and
   50 with the shipped default model (windows reaching 400 samples back), stepped by the
   core's compiled loop (``predictor_run``: the C entry point called per sample, as the 500 Hz
   cycle calls it); the minimum over 5 runs of the whole recording's mean (the machine is
   shared). ``cv`` and ``arx-online`` for scale.
2. The same predictors over 1e5 samples of history (the recording repeated): the mean µs per
   sample of the samples 1e3 … 1.1e4 and 9.2e4 … 1.02e5 (flat in the history = equal).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from cocarry.core.pred_common import OUT  # noqa: E402
from cocarry.core.predictor import predictor_run  # noqa: E402
from cocarry.intention import make_predictor  # noqa: E402
from cocarry.trajectories import SensorNoise, thesis_trajectory  # noqa: E402

NAMES = ("cv", "arx-online", "direct", "mix")


def mean_us(pred, pos, frc, runs=5) -> float:
    """Minimum over ``runs`` of the mean µs per sample of the compiled loop (fresh state)."""
    best = np.inf
    out = np.empty((len(pos), OUT.size))
    for _ in range(runs):
        pred.reset(pos[0])
        step = pred.core_entries[0]
        p, s = pred.core_arrays
        t0 = time.perf_counter()
        predictor_run(step, p, s, pos, frc, out)
        best = min(best, (time.perf_counter() - t0) / len(pos) * 1e6)
    return best


def main() -> None:
    tr = thesis_trajectory("mjt4", mass=5.0)
    pos = np.ascontiguousarray(tr.position)
    frc = np.ascontiguousarray(SensorNoise(seed=0).apply(tr.force))
    for name in NAMES:                        # compile / load first
        make_predictor(name, 10).predict_batch(pos[:50], frc[:50])
    print(f"µs per sample, compiled loop, mjt4 ({len(pos)} samples, 500 Hz), min of 5 runs:")
    for name in NAMES:
        cells = [f"H={H}: {mean_us(make_predictor(name, H), pos, frc):6.2f}" for H in (10, 50)]
        print(f"  {name:11s} " + "   ".join(cells))
    reps = int(np.ceil(102_000 / len(pos)))
    lp = np.ascontiguousarray(np.vstack([pos] * reps)[:102_000])
    lf = np.ascontiguousarray(SensorNoise(seed=1).apply(np.vstack([tr.force] * reps)[:102_000]))
    print("history: mean µs/sample of samples 1e3..1.1e4 and 9.2e4..1.02e5 (H = 50), min of 5:")
    for name in NAMES:
        best_e, best_l = np.inf, np.inf
        for _ in range(5):
            pred = make_predictor(name, 50)
            pred.reset(lp[0])
            step, (p, s) = pred.core_entries[0], pred.core_arrays
            out = np.empty((10_000, OUT.size))
            predictor_run(step, p, s, lp[:1000], lf[:1000], out)
            t0 = time.perf_counter()
            predictor_run(step, p, s, lp[1000:11_000], lf[1000:11_000], out)
            best_e = min(best_e, (time.perf_counter() - t0) * 1e2)
            rest = np.empty((81_000, OUT.size))
            predictor_run(step, p, s, lp[11_000:92_000], lf[11_000:92_000], rest)
            t0 = time.perf_counter()
            predictor_run(step, p, s, lp[92_000:102_000], lf[92_000:102_000], out)
            best_l = min(best_l, (time.perf_counter() - t0) * 1e2)
        print(f"  {name:11s} {best_e:6.2f} -> {best_l:6.2f} (ratio {best_l / best_e:.2f}); "
              f"state {make_predictor(name, 50).core_arrays[1].size} floats")


if __name__ == "__main__":
    main()
