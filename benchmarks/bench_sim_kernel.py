"""Time the simulation side of one 2 ms cycle: compiled kernels vs the Python SimBackend.

Run: ``PYTHONPATH=src python benchmarks/bench_sim_kernel.py [--repeats R] [--breakdown]``

The commanded poses are recorded once from a Python closed-loop run of ``thesis_ch6`` (all 3500
cycles), then replayed through

* the Python backend: ``read`` + ``command_pose`` + ``wait_period`` (human world hook inside) +
  the log's ``interaction_force`` — the simulation side of ``run_scenario``'s loop;
* the kernels: ``sim_read`` + ``sim_command_pose`` + ``sim_wait_period``, looped inside one
  ``@jit`` function (no Python per cycle), with the defaults of ``pack_sim`` (first physics
  step of a period = ``mj_step2``, no sensors inside the physics steps, no collision detection)
  and with the Python backend's exact MuJoCo calls (``reuse_forward=False,
  substep_sensors=True, skip_collision=False``), and those exact calls on a model with
  collision detection off (``mjDSBL_CONTACT`` in the model; no geom of the scene can collide);
  the final states of all runs must be bit-identical;
* the bare MuJoCo part alone (4 x ``mj_step`` + ``mj_forward`` per cycle, from numba), with and
  without collision detection.

Each figure is the best of ``--repeats`` runs of the whole scenario (a fresh backend each run),
in microseconds per cycle (wall clock; the machine is shared, so the best run is the least
disturbed one).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from cocarry._mujoco_c import mj_forward, mj_step
from cocarry.core.jit import jit
from cocarry.robot._sim_kernel import (
    STATE_SIZE,
    WORLD_SIZE,
    pack_sim,
    sim_command_pose,
    sim_read,
    sim_wait_period,
)
from cocarry.system.runner import attach_human, build_run, warm_up_kernels
from cocarry.system.scenario import load_scenario


@jit
def _kernel_loop(sim, P, Q, state, world):
    for k in range(P.shape[0]):
        sim_read(sim, state)
        sim_command_pose(sim, P[k], Q[k])
        sim_wait_period(sim, world)


@jit
def _read_loop(sim, state, n):
    for _ in range(n):
        sim_read(sim, state)


@jit
def _pose_loop(sim, P, Q):
    for k in range(P.shape[0]):
        sim_command_pose(sim, P[k], Q[k])


@jit
def _mujoco_loop(mptr, dptr, n, substeps):
    for _ in range(n):
        for _ in range(substeps):
            mj_step(mptr, dptr)
        mj_forward(mptr, dptr)


def _fresh(scen, contact=True):
    model, backend, pipeline, n = build_run(scen)
    if not contact:
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    human = attach_human(scen, model, backend, n)
    state = backend.start()
    return model, backend, pipeline, n, human, state


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/thesis_ch6.toml")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--breakdown", action="store_true",
                    help="also time sim_read alone and sim_command_pose alone (the recorded "
                         "poses, no physics in between)")
    args = ap.parse_args(argv)
    scen = load_scenario(args.scenario)
    warm_up_kernels()
    # record the commanded poses of a Python closed-loop run
    _, b, p, n, h, st = _fresh(scen)
    p.reset(st)
    P, Q = np.zeros((n, 3)), np.zeros((n, 4))
    for k in range(n):
        out = p.step(b.read())
        P[k], Q[k] = out.p_c, out.q_c
        b.command_pose(out.p_c, out.q_c)
        b.wait_period()
    perf = time.perf_counter
    state, world = np.zeros(STATE_SIZE), np.zeros(WORLD_SIZE)

    def python_run():
        _, b, _, n, h, _ = _fresh(scen)
        c = h.coupling
        t0 = perf()
        for k in range(n):
            b.read()
            b.command_pose(P[k], Q[k])
            b.wait_period()
            c.interaction_force(b.data)
        return (perf() - t0) / n, b.data.qpos.copy()

    def kernel_run(contact=True, fast=True):
        _, b, _, n, h, _ = _fresh(scen, contact)
        sim = pack_sim(b, h, n, reuse_forward=fast, substep_sensors=not fast,
                       skip_collision=fast)
        t0 = perf()
        _kernel_loop(sim, P, Q, state, world)
        return (perf() - t0) / n, b.data.qpos.copy()

    def mujoco_run(contact=True):
        m, b, _, n, _, _ = _fresh(scen, contact)
        t0 = perf()
        _mujoco_loop(m._address, b.data._address, n, b.substeps)
        return (perf() - t0) / n

    def read_run():
        _, b, _, n, h, _ = _fresh(scen)
        sim = pack_sim(b, h, n)
        t0 = perf()
        _read_loop(sim, state, n)
        return (perf() - t0) / n

    def pose_run():
        _, b, _, n, h, _ = _fresh(scen)
        sim = pack_sim(b, h, n)
        t0 = perf()
        _pose_loop(sim, P, Q)
        return (perf() - t0) / n

    kernel_run()            # compile / load from cache
    mujoco_run()
    if args.breakdown:
        read_run()
        pose_run()
    best = {}
    finals = {}
    for _ in range(args.repeats):
        for name, fn in (("python", python_run), ("kernel", kernel_run),
                         ("kernel_mj_step", lambda: kernel_run(fast=False)),
                         ("kernel_nocontact", lambda: kernel_run(False, fast=False))):
            dt, q = fn()
            best[name] = min(best.get(name, np.inf), dt)
            finals[name] = q
        extra = (("read", read_run), ("pose", pose_run)) if args.breakdown else ()
        for name, fn in (("mujoco", mujoco_run), ("mujoco_nocontact", lambda: mujoco_run(False)),
                         *extra):
            best[name] = min(best.get(name, np.inf), fn())
    same = all(np.array_equal(finals["python"], finals[k])
               for k in ("kernel", "kernel_mj_step", "kernel_nocontact"))
    print(f"scenario {scen.name}: {n} cycles, best of {args.repeats} runs, us per 2 ms cycle")
    print(f"  python backend (read + command_pose + wait_period + interaction_force): "
          f"{best['python'] * 1e6:7.1f}")
    print(f"  compiled kernels (sim_read + sim_command_pose + sim_wait_period):       "
          f"{best['kernel'] * 1e6:7.1f}")
    print(f"  compiled kernels, the Python backend's MuJoCo calls (4 mj_step, sensors):"
          f"{best['kernel_mj_step'] * 1e6:7.1f}")
    print(f"  compiled kernels, exact calls, model with collision detection off:      "
          f"{best['kernel_nocontact'] * 1e6:7.1f}")
    print(f"  MuJoCo alone (4 x mj_step + mj_forward):                                "
          f"{best['mujoco'] * 1e6:7.1f}")
    print(f"  MuJoCo alone, collision detection off:                                  "
          f"{best['mujoco_nocontact'] * 1e6:7.1f}")
    if args.breakdown:
        print(f"  sim_read alone:                                                         "
              f"{best['read'] * 1e6:7.2f}")
        print(f"  sim_command_pose alone (IK):                                            "
              f"{best['pose'] * 1e6:7.2f}")
    print(f"  final joint angles identical in all four runs: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
