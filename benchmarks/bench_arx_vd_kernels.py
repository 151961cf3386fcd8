"""Per-call cost of the compiled arx-thesis and variable-damping steps, measured inside numba.

Inputs are the (tcp, force) log of a closed-loop run of ``scenarios/thesis_ch6.toml``; the
kernels run over the whole run in one compiled loop (so no Python call overhead is counted),
repeated ``--repeat`` times from the freshly reset state; the minimum is reported (the machine
is shared). Also: the ARX step without refits (forecast only), one single-axis refit on a full
500-sample window (the staggered cycle's extra cost) and a three-axis refit, and the Python
objects' cost per step for comparison.

    PYTHONPATH=src python benchmarks/bench_arx_vd_kernels.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cocarry.core.jit import jit
from cocarry.impedance import make_estimator
from cocarry.impedance._vd_kernel import pack_vd, vd_step
from cocarry.intention import make_predictor
from cocarry.intention._arx_kernel import I_REFIT, arx_refit, arx_step, pack_arx

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "thesis_ch6.toml"


@jit
def _arx_run(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, X, F, out):
    bad = 0
    for k in range(X.shape[0]):
        bad += arx_step(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, X[k], F[k], out[k])
    return bad


@jit
def _arx_refits(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, a0, a1, n):
    acc = 0
    for _ in range(n):
        acc += arx_refit(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, a0, a1)
    return acc


@jit
def _vd_run(vpar, sos, zi, vstate, zf, X, F, out):
    bad = 0
    for k in range(X.shape[0]):
        bad += vd_step(vpar, sos, zi, vstate, zf, X[k], F[k], out[k])
    return bad


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    from cocarry.system.runner import run_scenario
    from cocarry.system.scenario import load_scenario

    log = run_scenario(load_scenario(SCENARIO)).log
    X, F = np.ascontiguousarray(log["tcp"]), np.ascontiguousarray(log["force"])
    n = len(X)
    out = np.empty((n, 3))

    def arx_fresh(**kw):
        p = make_predictor("arx-thesis", 50, 0.002, stagger=True, **kw)
        p.reset(X[0])
        return p, pack_arx(p)

    _, st0 = arx_fresh()
    _arx_run(*[a.copy() for a in st0], X[:30], F[:30], out[:30])          # compile / load
    print(f"thesis_ch6 run: {n} samples")
    for so in (False, True):
        _, st0 = arx_fresh(stable_only=so)
        t = _best(lambda st0=st0: _arx_run(*[a.copy() for a in st0], X, F, out), args.repeat)
        print(f"arx_step (stagger, stable_only={so}), mean over the run incl. refits: "
              f"{t / n * 1e6:.2f} us/call")
    # forecast only: a packed state with a model, refits pushed out of reach
    p, _ = arx_fresh()
    for k in range(n):
        p.step(X[k], F[k])
    st_full = pack_arx(p)
    st = [a.copy() for a in st_full]
    st[0][I_REFIT] = 10 ** 9
    st[3][1] = 10 ** 9 + 5                  # phase n % refit = 5: no staggered refit
    t = _best(lambda: _arx_run(*st, X, F, out), args.repeat)
    print(f"arx_step without a refit (forecast only): {t / n * 1e6:.2f} us/call")
    m = 200
    _arx_refits(*[a.copy() for a in st_full], 0, 1, 2)
    for a0, a1, label in ((0, 1, "one axis (stagger)"), (0, 3, "three axes")):
        st = [a.copy() for a in st_full]
        t = _best(lambda st=st, a0=a0, a1=a1: _arx_refits(*st, a0, a1, m), args.repeat)
        print(f"arx_refit {label} on a 500-sample window: {t / m * 1e6:.2f} us/call")

    e = make_estimator("variable-damping", 0.002, mass=3.0, b_c=0.0, p_max=0.02, p_min=-0.02)
    e.reset()
    sv0 = pack_vd(e)
    out4 = np.empty((n, 4, 3))
    _vd_run(*[a.copy() for a in sv0], X[:30], F[:30], out4[:30])
    t = _best(lambda: _vd_run(*[a.copy() for a in sv0], X, F, out4), args.repeat)
    print(f"vd_step: {t / n * 1e6:.3f} us/call")

    # the Python reference objects, per step (includes the Python call overhead)
    p = make_predictor("arx-thesis", 50, 0.002, stagger=True)
    t = _best(lambda: (p.reset(X[0]), [p.step(X[k], F[k]) for k in range(n)]), 3)
    print(f"python WindowedARX.step: {t / n * 1e6:.1f} us/call")
    t = _best(lambda: (e.reset(), [e.step(X[k], F[k]) for k in range(n)]), 3)
    print(f"python VariableDamping.step: {t / n * 1e6:.1f} us/call")


if __name__ == "__main__":
    main()
