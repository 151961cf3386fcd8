"""Time the compiled admittance step (``control/_admittance_kernel.py``) from inside numba.

Run: ``PYTHONPATH=src python benchmarks/bench_admittance_kernel.py [--cycles N] [--repeat R]``

The controller is the one ``scenarios/thesis_ch6.toml``'s Pipeline builds (diagonal
parameters, energy tank, safety limits, pipeline hand-over with use_stiffness = false), driven
by a hand-guiding-like wrench (slow sinusoids + noise) and a variable-damping estimate that
moves every cycle in [-20, 60] N s/m (so the hand-over and the tank's energy terms run, and
the tank's passive fallback now and then). A @jit loop calls ``admittance_step`` ``--cycles``
times; the best of ``--repeat`` runs is reported per call (the machine is shared: the best run
is the least preempted). For comparison the same inputs through the Python reference
(``Pipeline._update_impedance`` + ``AdmittanceController.step``) are timed too, and the
two logs are compared (they must agree bit for bit).
"""

from __future__ import annotations

import argparse
import math
import time
from types import SimpleNamespace

import numpy as np

from cocarry.control._admittance_kernel import (
    I_NFALL,
    N_OUT,
    O_PC,
    O_TANK,
    admittance_step,
    pack_admittance,
)
from cocarry.control.admittance import AdmittanceController
from cocarry.control.safety import SafetyLimits
from cocarry.control.tank import EnergyTank
from cocarry.core.jit import jit
from cocarry.system.pipeline import Pipeline

QD = np.array([0.5, 0.5, -0.5, 0.5])
PD = np.array([0.6, -0.4, 0.5])


@jit
def _loop(cfg, state, istate, req, used, sent, mats, force, torque, p_d, q_d, est_d, est_k,
          est_m, log):
    out = np.empty(log.shape[1])
    bad = 0
    for i in range(force.shape[0]):
        code = admittance_step(cfg, state, istate, req, used, sent, mats, force[i], torque[i],
                               p_d[i], q_d, est_d[i], est_k, est_m, True, np.inf, out)
        bad += code != 0
        log[i] = out
    return bad


def _controller():
    tank = EnergyTank(initial=5.0, t_min=0.05, t_max=20.0, t_enable=0.05 + 0.1 * 19.95)
    limits = SafetyLimits(max_speed=0.5, max_acceleration=5.0, reach_start=1.05, reach_max=1.2)
    ctrl = AdmittanceController(mass=np.full(3, 3.0), damping=np.full(3, 30.0),
                                stiffness=np.full(3, 15.0), rot_mass=np.full(3, 1.5),
                                rot_damping=np.full(3, 6.4807), rot_stiffness=np.full(3, 7.0),
                                dt=0.002, tank=tank, limits=limits, max_force=100.0,
                                max_torque=1e3)
    ctrl.set_parameters(mass=np.full(3, 3.0), damping=np.full(3, 30.0),
                        stiffness=np.full(3, 15.0))
    ctrl.reset(PD, QD, PD, QD)
    sent = {"mass": [3.0] * 3, "damping": [30.0] * 3, "stiffness": [15.0] * 3}
    pipe = SimpleNamespace(ctrl=ctrl, _sent_f=sent, _sent={k: np.array(v)
                                                            for k, v in sent.items()},
                           _use_k=False, _use_m=False)
    return ctrl, pipe


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    n = args.cycles
    rng = np.random.default_rng(args.seed)
    t = np.arange(n) * 0.002
    force = np.stack([15 * np.sin(1.3 * t), 10 * np.sin(0.7 * t + 1), 5 * np.cos(t)], 1)
    force += rng.normal(0, 0.35, (n, 3))
    torque = rng.normal(0, 0.05, (n, 3))
    p_d = PD + 0.05 * np.stack([np.sin(0.5 * t), np.cos(0.4 * t) - 1, 0 * t], 1)
    est_d = 20.0 + 40.0 * np.stack([np.sin(0.9 * t), np.sin(1.1 * t + 2), np.sin(0.3 * t)], 1)
    est_k, est_m = np.zeros(3), np.zeros(3)

    best = math.inf
    log = np.empty((n, N_OUT))
    for _ in range(args.repeat + 1):          # the first run compiles / loads the cache
        ctrl, pipe = _controller()
        arrs = pack_admittance(ctrl, pipe)
        t0 = time.perf_counter()
        bad = _loop(*arrs, force, torque, p_d, QD, est_d, est_k, est_m, log)
        best = min(best, time.perf_counter() - t0)
    print(f"compiled: {1e6 * best / n:.3f} us per admittance_step (best of {args.repeat}, "
          f"{n} cycles, {bad} faults, tank fallbacks {arrs[2][I_NFALL]})")

    ctrl, pipe = _controller()
    py_pc = np.empty((n, 3))
    py_tank = np.empty(n)
    t0 = time.perf_counter()
    for i in range(n):
        Pipeline._update_impedance(pipe, SimpleNamespace(damping=est_d[i], stiffness=est_k,
                                                         mass=est_m))
        py_pc[i], _ = ctrl.step(force[i], torque[i], p_d[i], QD)
        py_tank[i] = ctrl.tank_level
    wall = time.perf_counter() - t0
    same = np.array_equal(py_pc, log[:, O_PC:O_PC + 3]) and np.array_equal(py_tank,
                                                                            log[:, O_TANK])
    print(f"python:   {1e6 * wall / n:.1f} us per _update_impedance + step; logs "
          f"{'bit-identical' if same else 'DIFFER'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
