"""Time one full control cycle: admittance + energy tank + safety limits + IK + gravity + PD.

Run: ``PYTHONPATH=src python benchmarks/bench_control.py [--cycles N] [--breakdown]``

The controller is driven by a realistic hand-guiding wrench (slowly varying force + UR10e sensor
noise) and closed around the MuJoCo plant, so the IK warm start and limits behave as in use; only
``ControlStack.step`` plus the per-cycle parameter update are timed (the plant is not).
Prints p50/p90/p99/max in microseconds, both wall-clock and thread CPU time: the machine is
shared, so wall-clock tails include time the process was preempted; CPU time does not.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from cocarry.control import AdmittanceController, ControlStack, EnergyTank, RateLimiter
from cocarry.robot import ur10e
from cocarry.robot.plant import Plant


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--warmup", type=int, default=200,
                    help="untimed cycles first (loads the compiled IK from numba's cache)")
    ap.add_argument("--constant-parameters", action="store_true",
                    help="do not change the damping every cycle")
    ap.add_argument("--breakdown", action="store_true",
                    help="also time admittance step / IK / PD separately (CPU time; the wrappers "
                         "add ~1 us each to the total)")
    args = ap.parse_args(argv)
    adm = AdmittanceController(mass=3.0, damping=13.4164, stiffness=15.0, rot_mass=1.5,
                               rot_damping=6.4807, rot_stiffness=7.0, dt=0.002,
                               tank=EnergyTank(), rate_limiter=RateLimiter())
    stack = ControlStack(adm)
    plant = Plant()
    q0 = ur10e.HOME + np.array([0.2, 0.3, -0.4, 0.1, 0.2, 0.0])
    plant.reset(q0)
    p_d, q_d = stack.reset(q0)
    rng = np.random.default_rng(args.seed)
    parts = {}
    if args.breakdown:
        def timed(name, fn):
            def wrapper(*a, **k):
                c = time.thread_time_ns()
                r = fn(*a, **k)
                parts[name] = time.thread_time_ns() - c
                return r
            return wrapper
        adm.step = timed("admittance", adm.step)
        stack.ik.solve = timed("IK", stack.ik.solve)
        stack.pd.torque = timed("PD+gravity", stack.pd.torque)
    comp = np.empty((args.cycles, 3))
    times = np.empty(args.cycles)
    cpu = np.empty(args.cycles)
    gc.disable()
    for i in range(-args.warmup, args.cycles):
        t = i * 0.002
        f = np.array([8 * np.sin(0.7 * t), 6 * np.sin(0.5 * t + 1), 4 * np.cos(0.3 * t)])
        f += rng.normal(0, [0.35, 0.22, 0.20])
        tq = np.array([0.0, 0.0, 0.3 * np.sin(0.4 * t)])
        q, qd = plant.q, plant.qd
        c0 = time.thread_time_ns()
        t0 = time.perf_counter_ns()
        if not args.constant_parameters:
            adm.damping = 13.4164 + 5 * np.sin(t)       # parameters change every cycle
        tau = stack.step(f, tq, p_d, q_d, q, qd)
        if i < 0:
            plant.step(tau)
            continue
        times[i] = (time.perf_counter_ns() - t0) * 1e-3
        cpu[i] = (time.thread_time_ns() - c0) * 1e-3
        if args.breakdown:
            comp[i] = parts["admittance"], parts["IK"], parts["PD+gravity"]
        plant.step(tau)
    gc.enable()
    print(f"control cycle (admittance+tank+limits+IK+gravity+PD), {args.cycles} cycles, "
          f"IK iterations/cycle <= {stack.ik_iterations}, IK failures {stack.n_ik_fail}, "
          f"tank fallbacks {adm.tank.n_fallback}")
    for name, x in (("wall", times), ("cpu", cpu)):
        p50, p90, p99 = np.percentile(x, [50, 90, 99])
        print(f"  {name:4s}: p50 {p50:.1f} us, p90 {p90:.1f} us, p99 {p99:.1f} us, "
              f"max {x.max():.1f} us")
    if args.breakdown:
        comp *= 1e-3
        slow = cpu >= np.percentile(cpu, 99)
        for j, name in enumerate(("admittance", "IK", "PD+gravity")):
            p50, p90, p99 = np.percentile(comp[:, j], [50, 90, 99])
            print(f"  {name:10s} cpu: p50 {p50:.1f} us, p90 {p90:.1f} us, p99 {p99:.1f} us; "
                  f"median {np.median(comp[slow, j]):.1f} us in the slowest 1 % of cycles")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
