"""Per-sample cost of every intention predictor, arx-online's cost vs history length, and the
cold compile time of the core's predictor dispatcher.

Run: ``OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/bench_predictors.py [--cold]``

1. µs per sample at 500 Hz on mjt4 (5 kg force + sensor noise) for H = 10 and 50, every
   predictor of :data:`cocarry.intention.NAMES`, **called from compiled code** (the core's
   ``predictor_step`` in a compiled loop, each sample timed with ``clock_gettime``, as the
   compiled 500 Hz cycle calls it). Each sample's cost is its minimum over 5 runs (the
   machine is shared: a run is preempted for milliseconds at random samples, a sample's own
   cost is the same in every run); of those: the mean, the median, the worst sample (what
   must fit in the 2 ms cycle: the windowed ARX and minjerk refit every ``refit`` samples)
   and how many samples cost more than 50 µs (the refits). ``step()`` is the Python method
   (input checks, one dispatcher call), mean of one run, for comparison. ``sbl`` is
   Python-only (called back from compiled code).
2. ``arx-online``: µs per sample after 1e3 and after 1e5 samples of history — O(1) per sample
   means both numbers agree.
3. ``--cold``: deletes numba's cache files (``*.nbi``, ``*.nbc``) of ``src/cocarry/core`` and
   times, in a fresh process, the import of ``cocarry.intention`` and the first call of the
   dispatcher (``cocarry.intention._base.warm_up``: every predictor kind compiles at once),
   then the same in a second process (loaded from the cache); wall and CPU time (on the shared
   machine the wall time depends on the other load).
BLAS is pinned to one thread (multi-threaded BLAS makes tiny matrix operations 10–100× slower
on a shared 2-core machine).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from numba import njit, types  # noqa: E402

from cocarry.core.pred_common import OUT  # noqa: E402
from cocarry.intention import NAMES, make_predictor  # noqa: E402
from cocarry.trajectories import SensorNoise, thesis_trajectory  # noqa: E402

CORE = Path(__file__).resolve().parents[1] / "src" / "cocarry" / "core"

_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32,
                                                                      types.voidptr))
_CLOCK_MONOTONIC = 1
_OUT_SIZE = OUT.size


@njit(cache=False)
def _timed_run(step, reset, p, s, X, F, ns):
    """The predictor's C entry points over the recording (what the cycle calls), ``ns[k]`` the
    nanoseconds of sample ``k``."""
    ts = np.zeros(2, np.int64)
    out = np.zeros(_OUT_SIZE)
    x0 = X[0].copy()
    reset(p.ctypes, p.shape[0], s.ctypes, s.shape[0], x0.ctypes)
    for k in range(X.shape[0]):
        x, f = X[k].copy(), F[k].copy()
        for c in range(_OUT_SIZE):
            out[c] = 0.0
        _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes)
        t0 = ts[0] * 1_000_000_000 + ts[1]
        step(p.ctypes, p.shape[0], s.ctypes, s.shape[0], x.ctypes, f.ctypes, out.ctypes)
        _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes)
        ns[k] = ts[0] * 1_000_000_000 + ts[1] - t0


def _settings(name, pos, dt):
    """The oracles need the intended motion: here the recording itself."""
    if name not in ("oracle", "oracle-freehand"):
        return {}
    vel = np.gradient(pos, dt, axis=0)
    motion = {"position": pos, "velocity": vel}
    if name == "oracle":
        return {**motion, "acceleration": np.gradient(vel, dt, axis=0)}
    return {**motion, "mass": 2.0, "damping": 40.0, "stiffness": 400.0}


def compiled_us(make, pos, frc, runs: int = 5) -> np.ndarray:
    """µs of every sample of the dispatcher in compiled code, the minimum over ``runs`` runs
    of fresh predictors from ``make()``."""
    best = None
    for _ in range(runs):
        pred = make()               # alive while its arrays run (sbl is called back)
        p, s = pred.core_arrays
        step, reset = pred.core_entries
        ns = np.zeros(len(pos), np.int64)
        _timed_run(step, reset, p, s, pos, frc, ns)
        best = ns if best is None else np.minimum(best, ns)
    return best / 1e3


def python_step_us(pred, pos, frc) -> float:
    """Mean µs per ``step()`` call (input checks and one dispatcher call)."""
    pred.reset(pos[0])
    step = pred.step
    t0 = time.perf_counter()
    for k in range(len(pos)):
        step(pos[k], frc[k])
    return 1e6 * (time.perf_counter() - t0) / len(pos)


def cold_start() -> None:
    removed = [f for f in CORE.glob("__pycache__/*") if f.suffix in (".nbi", ".nbc")]
    for f in removed:
        f.unlink()
    code = ("import time\nt0 = time.perf_counter()\n"
            "from cocarry.intention._base import warm_up\n"
            "t1, c1 = time.perf_counter(), time.process_time()\nwarm_up()\n"
            "t2, c2 = time.perf_counter(), time.process_time()\n"
            "print(f'{t1 - t0:.2f} {t2 - t1:.2f} {c2 - c1:.2f}')\n")
    env = dict(os.environ, PYTHONPATH=str(CORE.parents[1]) + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    env.pop("NUMBA_CACHE_DIR", None)
    print(f"\ncold start of the predictor dispatcher ({len(removed)} cache files of "
          f"src/cocarry/core removed):")
    for label in ("cold (compile)", "warm (cache)"):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        imp, first, cpu = out.stdout.split()
        print(f"  {label:15s} import cocarry.intention {imp} s, first dispatcher call "
              f"{first} s (CPU {cpu} s)")


def main() -> None:
    tr = thesis_trajectory("mjt4", mass=5.0)
    pos = np.ascontiguousarray(tr.position)
    frc = np.ascontiguousarray(SensorNoise(seed=0).apply(tr.force))
    dt = tr.dt
    make_predictor("hold", 1).predict_batch(pos[:2], frc[:2])      # compile / load first
    hold = make_predictor("hold", 1)
    _timed_run(*hold.core_entries, *hold.core_arrays, pos[:2], frc[:2], np.zeros(2, np.int64))
    print(f"per-sample cost on mjt4 ({len(pos)} samples, 500 Hz) [µs/sample], called from "
          "compiled code (per-sample minimum of 5 runs): mean / median / worst sample, "
          "samples > 50 µs; step(): the Python method's mean")
    print(f"{'predictor':16s} {'H=10':>31s} {'step()':>7s}   {'H=50':>31s} {'step()':>7s}")
    for name in NAMES:
        cells = []
        for H in (10, 50):
            st = _settings(name, pos, dt)
            us = compiled_us(lambda n=name, H=H, st=st: make_predictor(n, H, dt, **st), pos,
                             frc, runs=1 if name == "sbl" else 5)
            py = python_step_us(make_predictor(name, H, dt, **st), pos, frc)
            cells.append(f"{us.mean():7.2f} /{np.median(us):6.2f} /{us.max():6.0f} "
                         f"({int((us > 50).sum()):4d}) {py:7.1f}")
        print(f"{name:16s} " + "   ".join(cells))

    # arx-online vs history length: a 1e5-sample excitation (repeated trajectory + noise)
    reps = int(np.ceil(102_000 / len(pos)))
    long_pos = np.ascontiguousarray(np.vstack([pos] * reps)[:102_000])
    long_frc = np.ascontiguousarray(
        SensorNoise(seed=1).apply(np.vstack([tr.force] * reps)[:102_000]))
    p = make_predictor("arx-online", 50)
    ns = np.zeros(len(long_pos), np.int64)
    _timed_run(*p.core_entries, *p.core_arrays, long_pos, long_frc, ns)
    early = float(np.median(ns[1_000:2_000])) / 1e3
    late = float(np.median(ns[100_000:101_000])) / 1e3
    print(f"\narx-online H=50 (compiled): median {early:.2f} µs/sample after 1e3 samples, "
          f"{late:.2f} µs/sample after 1e5 samples (ratio {late / early:.2f}); state "
          f"{p.core_arrays[1].size} floats")
    if "--cold" in sys.argv:
        cold_start()


if __name__ == "__main__":
    main()
