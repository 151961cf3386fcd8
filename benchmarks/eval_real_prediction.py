"""Leave-one-out on the two real recordings: every online method vs ``cv`` (issue 15).

Run: ``PYTHONPATH=src python benchmarks/eval_real_prediction.py [--rate 50] [--data DIR]
[--simulated]`` (``--simulated``: also the shipped default model on simulated-human runs it
was not trained on)
(~1 min; the recordings ``physical_traj_{1,2}.csv`` are looked for in ``../shared/data/thesis``
beside the repo and are never committed).

Protocol: online H-step prediction (horizons in samples, the recordings read with ``--format
thesis --rate 50``: base-frame force). ``direct`` and ``mix`` are trained on the *other*
recording only (``fit_direct``: ridge by blocked CV within it; the mix prior = the experts'
errors on it); every other method runs with its shipped defaults (nothing tuned, the guards
on; ``narx`` the shipped model). Printed per test recording and H ∈ {10, 20, 50}: the 3-D
RMSE ratio to ``cv`` (shipped default, window 1) and the worst 2 s window of that ratio
(``sqrt(Σ_w e² / Σ_w e_cv²)`` over every window of ``2 s · rate`` consecutive targets).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cocarry.intention import METHODS, fit_direct, make_predictor, online_protocol
from cocarry.trajectories import read_trajectory

HORIZONS = (10, 20, 50)
ROOT = Path(__file__).resolve().parents[1]


def windowed_worst(e2: np.ndarray, c2: np.ndarray, w: int) -> float:
    """Largest ``sqrt(Σ e2 / Σ c2)`` over windows of ``w`` consecutive samples."""
    a = np.concatenate([[0.0], np.cumsum(e2)])
    b = np.concatenate([[0.0], np.cumsum(c2)])
    w = min(w, len(e2))
    return float(np.max(np.sqrt((a[w:] - a[:-w]) / (b[w:] - b[:-w]))))


GUARDED = ("arx", "arx-online", "minjerk")


def evaluate(recs: dict, rate: float, methods=METHODS, horizons=HORIZONS,
             guard: bool = True) -> dict:
    """``{(method, H, test): (ratio, worst_window_ratio, rmse_m)}`` (see module docstring)."""
    dt = 1.0 / rate
    names = list(recs)
    out = {}
    for test in names:
        train = [n for n in names if n != test]
        model = fit_direct([(recs[n].position, recs[n].force) for n in train], dt,
                           horizons=horizons)
        te = recs[test]
        for H in horizons:
            e_cv = online_protocol(make_predictor("cv", H, dt=dt), te.position,
                                   te.force)["error"]
            c2 = np.sum(e_cv**2, axis=1)
            for m in methods:
                kw = {"model": model} if m in ("direct", "mix") else {}
                if m in GUARDED and not guard:
                    kw["guard"] = False
                with np.errstate(all="ignore"):
                    e = online_protocol(make_predictor(m, H, dt=dt, **kw), te.position,
                                        te.force)["error"]
                e2 = np.sum(e**2, axis=1)
                out[(m, H, test)] = (float(np.sqrt(e2.mean() / c2.mean())),
                                     windowed_worst(e2, c2, int(round(2.0 * rate))),
                                     float(np.sqrt(e2.mean())))
    return out


def table(res: dict, tests, methods=METHODS, horizons=HORIZONS) -> str:
    """Markdown: ratio to cv (worst 2 s window) per test recording and H."""
    head = " | ".join(f"H={H} test {t}" for H in horizons for t in tests)
    lines = [f"| method | {head} |", "|---|" + "---|" * (len(horizons) * len(tests))]
    for m in methods:
        cells = []
        for H in horizons:
            for t in tests:
                r, w, _ = res[(m, H, t)]
                cells.append(f"{r:.2f} ({w:.2f})")
        lines.append(f"| `{m}` | " + " | ".join(cells) + " |")
    cv = " | ".join(f"{1e3 * res[('cv', H, t)][2]:.1f} mm" for H in horizons for t in tests)
    lines.append(f"| `cv` RMSE | {cv} |")
    return "\n".join(lines)


def simulated_check(n_runs: int = 6, seed: int = 1, horizons=(10, 50)) -> str:
    """The shipped default model on simulated-human runs it was not trained on (seed 1; it was
    trained on seed 0): ratio to cv (worst 2 s window) for direct and mix, per run pooled."""
    from cocarry.system.predictor_data import simulated_recordings

    recs, dt, _ = simulated_recordings(n_runs, seed)
    lines = ["| method | " + " | ".join(f"H={H}" for H in horizons) + " |",
             "|---|" + "---|" * len(horizons)]
    for m in ("arx-online", "minjerk", "direct", "mix"):
        cells = []
        for H in horizons:
            e2s, c2s, worst = [], [], 0.0
            for pos, frc in recs:
                c = online_protocol(make_predictor("cv", H, dt=dt), pos, frc)["error"]
                e = online_protocol(make_predictor(m, H, dt=dt), pos, frc)["error"]
                e2, c2 = np.sum(e**2, axis=1), np.sum(c**2, axis=1)
                e2s.append(e2)
                c2s.append(c2)
                worst = max(worst, windowed_worst(e2, c2, int(round(2.0 / dt))))
            r = np.sqrt(np.concatenate(e2s).mean() / np.concatenate(c2s).mean())
            cells.append(f"{r:.2f} ({worst:.2f})")
        lines.append(f"| `{m}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "thesis"))
    ap.add_argument("--horizons", type=int, nargs="+", default=list(HORIZONS),
                    help="horizons [samples] (default 10 20 50)")
    ap.add_argument("--guard-off", action="store_true",
                    help="run arx, arx-online and minjerk without their cv fallback")
    ap.add_argument("--simulated", action="store_true",
                    help="also: the shipped default model on unseen simulated-human runs")
    args = ap.parse_args()
    files = {f"rec{k}": Path(args.data) / f"physical_traj_{k}.csv" for k in (1, 2)}
    missing = [str(f) for f in files.values() if not f.exists()]
    if missing:
        raise SystemExit(f"recordings not found: {', '.join(missing)}")
    recs = {k: read_trajectory(f, "thesis", args.rate) for k, f in files.items()}
    t0 = time.perf_counter()
    hs = tuple(args.horizons)
    res = evaluate(recs, args.rate, horizons=hs, guard=not args.guard_off)
    print(f"Leave-one-out, {args.rate:g} Hz, 3-D RMSE / cv's (worst 2 s window of the ratio); "
          "direct/mix trained on the other recording, every other method as shipped"
          + (" (arx, arx-online, minjerk without the cv fallback)" if args.guard_off else "")
          + ":\n")
    print(table(res, list(recs), horizons=hs))
    if args.simulated:
        print("\nShipped default model (trained on simulated runs, seed 0) on 6 unseen simulated "
              "runs (seed 1), 500 Hz, ratio to cv (worst 2 s window), shipped defaults:\n")
        print(simulated_check())
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
