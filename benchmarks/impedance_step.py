"""Per-call cost of the 500 Hz-path objects of the impedance area (human arm, estimators).

Run: ``PYTHONPATH=src python benchmarks/impedance_step.py`` (prints µs per call).
"""

import time

import numpy as np

from cocarry.human import HumanArm
from cocarry.impedance import Probe, make_estimator
from cocarry.trajectories import SensorNoise


def per_call(fn, n):
    t0 = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t0) / n * 1e6


def row(label, us):
    print(f"{label:45s} {us:7.1f} µs")


def main():
    z = np.zeros(3)
    x = np.full(3, 0.01)
    arm = HumanArm(1.0, 20.0, 500.0)
    row("HumanArm.force (3-parameter)", per_call(lambda k: arm.force(k * 0.002, x, z, z), 20000))
    armn = HumanArm(1.0, 20.0, 500.0, noise=SensorNoise(drift_std=0.05))
    row("HumanArm.sense (with sensor noise)", per_call(lambda k: armn.sense(k * 0.002, x, z, z),
                                                       20000))
    arm5 = HumanArm(1.0, 20.0, 500.0, grip=(3000.0, 40.0))
    row("HumanArm.force (5-parameter)", per_call(lambda k: arm5.force(k * 0.002, x, z, z), 20000))
    p = Probe()
    row("Probe.offset", per_call(lambda k: p.offset(k * 0.002), 20000))
    rng = np.random.default_rng(0)
    X = 1e-3 * rng.standard_normal((5000, 3))
    F = rng.standard_normal((5000, 3))
    for name in ("online", "bayes", "variable-damping", "iefd"):
        est = make_estimator(name)
        us = per_call(lambda k, est=est: est.step(X[k], F[k]), 5000)
        row(f"{name}.step" + (" (mean incl. a refit every 0.5 s)" if name == "iefd" else ""), us)


if __name__ == "__main__":
    main()
