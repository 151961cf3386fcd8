"""Per-sample cost of every impedance estimator called from compiled code, and the dispatcher's
cold compile time.

Run: ``PYTHONPATH=src python benchmarks/bench_estimators.py [--repeat 5] [--no-compile]``

1. Inputs: a simulated human (1.2 kg, 12 N·s/m, 110 N/m, K doubling at 4 s) leading an
   admittance robot with the default 3–10 Hz probe and UR10e sensor noise, 8 s at 500 Hz; the
   ``online`` estimator detects the change and refits on it.
2. Mean µs per sample inside compiled code: ``cocarry.core.estimator.estimator_run`` over the
   whole record (best of ``--repeat``), i.e. what the compiled 500 Hz cycle pays.
3. Per-sample distribution: every ``estimator_step`` call timed from Python, each sample's
   fastest of ``--repeat`` runs (the same input gives the same work, so this removes the
   scheduler's interruptions of a shared machine, not the expensive samples), minus the median
   cost of a ``constant`` estimator's call (the Python → compiled call itself): p50, p99, the
   worst sample, and the worst sample with a detected change (the change-point refit).
4. The object's ``step()`` from Python (input checks, the estimate object) for comparison.
5. Cold compile of the estimator dispatcher (``estimator_reset`` + ``estimator_step``, every
   kind): a fresh process with an empty ``NUMBA_CACHE_DIR`` (what deleting the ``*.nbi``/
   ``*.nbc`` files does), wall and CPU seconds; a second process loading that cache; and a
   fresh one that compiles the predictor dispatcher first (the estimators' marginal share).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from cocarry.core.est_common import OUT
from cocarry.core.estimator import estimator_reset, estimator_run, estimator_step
from cocarry.human import HumanArm, ParameterChange, simulate_interaction, task_intention
from cocarry.impedance import Probe, make_estimator
from cocarry.impedance.base import ConstantImpedance
from cocarry.trajectories import SensorNoise

DT = 0.002


def inputs():
    intent = task_intention([0, 0, 0], [0.25, -0.15, 0.1], 1.0, 2.0, 8.0)
    arm = HumanArm(1.2, 12.0, 110.0, intention=intent, changes=[ParameterChange(4.0,
                                                                               stiffness=220.0)],
                   noise=SensorNoise(drift_std=0.05, seed=0))
    tr = simulate_interaction(arm, 8.0, probe=Probe(start=1.0, seed=0), seed=0)
    return np.ascontiguousarray(tr.position), np.ascontiguousarray(tr.force)


def mean_compiled_us(est, X, F, repeat):
    out = np.empty((len(X), OUT.size))
    p, s = est.core_arrays
    best = np.inf
    for _ in range(repeat):
        estimator_reset(p, s)
        t0 = time.perf_counter()
        estimator_run(p, s, X, F, out)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(X)


def per_sample_us(est, X, F, repeat):
    p, s = est.core_arrays
    out = np.empty(OUT.size)
    perf = time.perf_counter
    ts = np.full(len(X), np.inf)
    changes = np.zeros(len(X), bool)
    for _ in range(repeat):
        seen = 0
        estimator_reset(p, s)
        for k in range(len(X)):
            x, f = X[k], F[k]
            t0 = perf()
            estimator_step(p, s, x, f, out)
            ts[k] = min(ts[k], perf() - t0)
            if hasattr(est, "changes") and est.changes > seen:
                changes[k], seen = True, est.changes
    return 1e6 * ts, changes


def object_step_us(est, X, F):
    est.reset()
    t0 = time.perf_counter()
    for xk, fk in zip(X, F, strict=True):
        est.step(xk, fk)
    return 1e6 * (time.perf_counter() - t0) / len(X)


_COLD = """
import sys, time
w0, c0 = time.perf_counter(), time.process_time()
import numpy as np
from cocarry.core.est_common import OUT
from cocarry.core.estimator import estimator_reset, estimator_step
from cocarry.impedance import make_estimator
w1, c1 = time.perf_counter(), time.process_time()
if sys.argv[1] == "after-predictor":      # numba's shared first-time work done by another stage
    from cocarry.intention import make_predictor
    from cocarry.core.predictor import predictor_reset, predictor_step
    from cocarry.core.pred_common import OUT as POUT
    pp, ps = make_predictor("cv", 10, 0.002).core_arrays
    predictor_reset(pp, ps, np.zeros(3))
    predictor_step(pp, ps, np.zeros(3), np.zeros(3), np.zeros(POUT.size))
    w1, c1 = time.perf_counter(), time.process_time()
est = make_estimator("variable-damping", 0.002)
p, s = est.core_arrays
estimator_reset(p, s)
estimator_step(p, s, np.zeros(3), np.zeros(3), np.zeros(OUT.size))
w2, c2 = time.perf_counter(), time.process_time()
print(f"{w1 - w0:.2f} {c1 - c0:.2f} {w2 - w1:.2f} {c2 - c1:.2f}")
"""


def cold_compile():
    rows = []
    for label, mode, fresh in (("cold (empty cache)", "alone", True),
                               ("warm (cache loaded)", "alone", False),
                               ("cold, after predictor", "after-predictor", True)):
        if fresh:
            cache = tempfile.TemporaryDirectory()
        env = dict(os.environ, NUMBA_CACHE_DIR=cache.name)
        res = subprocess.run([sys.executable, "-c", _COLD, mode], env=env, capture_output=True,
                             text=True, check=True)
        rows.append((label, *map(float, res.stdout.split())))
    cache.cleanup()
    print("\nestimator dispatcher (every kind), first estimator_reset + estimator_step:")
    for label, wi, _ci, wc, cc in rows:
        print(f"  {label:22s} compile/load {wc:6.2f} s wall, {cc:6.2f} s CPU   (import "
              f"{wi:.2f} s wall)")
    print("  ('after predictor': the predictor dispatcher compiled first in the same process, "
          "so numba's one-off work is not counted)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-compile", action="store_true", help="skip the cold-compile timing")
    args = ap.parse_args()
    X, F = inputs()
    ests = {"constant": ConstantImpedance(DT)}
    ests.update({name: make_estimator(name, DT) for name in
                 ("variable-damping", "online", "bayes", "iefd")})
    for est in ests.values():        # compile (or load) outside the timings
        mean_compiled_us(est, X[:10], F[:10], 1)
    per_sample_us(ests["constant"], X, F, 1)          # warm the timing loop itself
    base, _ = per_sample_us(ests["constant"], X, F, args.repeat)
    call = float(np.median(base))
    print(f"{len(X)} samples at 500 Hz; Python -> compiled call overhead {call:.2f} µs "
          "(median, subtracted below)")
    print(f"{'estimator':18s} {'compiled mean':>13s} {'p50':>7s} {'p99':>7s} {'worst':>8s} "
          f"{'worst at a change':>18s} {'object step()':>14s}   [µs/sample]")
    for name, est in ests.items():
        mean = mean_compiled_us(est, X, F, args.repeat)
        ts, changes = (base, np.zeros(len(X), bool)) if name == "constant" else \
            per_sample_us(est, X, F, 1 if name in ("bayes", "iefd") else args.repeat)
        ts = ts - call
        at_change = f"{ts[changes].max():8.1f} ({changes.sum()})" if changes.any() else "-"
        obj = object_step_us(est, X, F) if name != "constant" else float("nan")
        print(f"{name:18s} {mean:13.2f} {np.percentile(ts, 50):7.2f} "
              f"{np.percentile(ts, 99):7.2f} {ts.max():8.1f} {at_change:>18s} {obj:14.1f}")
    print("(bayes and iefd: Python call-backs from compiled code (objmode), one run; iefd refits "
          "every 0.5 s)")
    if not args.no_compile:
        cold_compile()


if __name__ == "__main__":
    main()
