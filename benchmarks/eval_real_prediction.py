"""Leave-one-out on the two real recordings: every online method vs ``cv`` (issue 15).

Run: ``PYTHONPATH=src python benchmarks/eval_real_prediction.py [--rate 50] [--data DIR]
[--simulated] [--scores] [--select-all] [--no-nested]`` (``--simulated``: also the shipped
default model on simulated-human runs it was not trained on; ``--scores``: the nested
selection's inner scores; ``--select-all``: the selection on both recordings, the shipped
default)
(~1 min; the recordings ``physical_traj_{1,2}.csv`` are looked for in ``../shared/data/thesis``
beside the repo and are never committed).

Protocol: online H-step prediction (horizons in samples, the recordings read with ``--format
thesis --rate 50``: base-frame force). ``direct`` and ``mix`` are trained on the *other*
recording only (``fit_direct``: ridge by blocked CV within it; the mix prior = the experts'
errors on it); every other method runs with its shipped defaults (nothing tuned, the guards
on; ``narx`` the shipped model). Printed per test recording and H ∈ {10, 20, 50}: the 3-D
RMSE ratio to ``cv`` (shipped default, window 1) and the worst 2 s window of that ratio
(``sqrt(Σ_w e² / Σ_w e_cv²)`` over every window of ``2 s · rate`` consecutive targets).

``mix`` is evaluated with a **nested selection** of its settings (:func:`select_mix`): for
each test recording, η ∈ :data:`ETA_GRID`, the memory ∈ :data:`MEMORY_GRID` and the expert
set ∈ ``EXPERT_SETS`` are chosen on the *training* recording alone — split in time into
halves, ``direct`` fitted on one half and ``mix`` run on the other, both ways — and the chosen
setting is then run once on the test recording (rows ``mix``; the chosen settings are printed).
The row ``mix (shipped)`` is the shipped defaults, which were chosen after looking at both
recordings' test results (not an honest estimate; shown for comparison).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cocarry.intention import METHODS, fit_direct, make_predictor, online_protocol
from cocarry.intention.direct import EXPERT_SETS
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
ETA_GRID = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
"""η tried by the nested selection of ``mix``."""
MEMORY_GRID = (0.5, 1.0, 2.0, 10.0)
"""Memories [s] tried by the nested selection of ``mix`` (the grid the shipped 2 s came from)."""
WORST_OK = 1.05
"""The issue's criterion: ``mix`` never worse than cv by more than 5 % over a 2 s window."""


def mix_grid():
    """Every ``mix`` setting the nested selection tries: ``{"eta", "memory", "experts"}``."""
    return [{"eta": eta, "memory": mem, "experts": ex}
            for ex in EXPERT_SETS for mem in MEMORY_GRID for eta in ETA_GRID]


def _ratios(pred_name, H, dt, pos, frc, c2, w, **kw):
    e = online_protocol(make_predictor(pred_name, H, dt=dt, **kw), pos, frc)["error"]
    e2 = np.sum(e**2, axis=1)
    return (float(np.sqrt(e2.mean() / c2.mean())), windowed_worst(e2, c2, w),
            float(np.sqrt(e2.mean())))


def select_mix(train_recs: list, rate: float, horizons=HORIZONS, grid=None) -> tuple:
    """The nested choice of ``mix``'s settings from the training recordings only.

    Each training recording is split in time into halves; ``direct`` is fitted (with its
    prior) on one half and every setting of ``grid`` (default :func:`mix_grid`) runs ``mix``
    on the other half, both ways (inner 2-fold, blocked in time: the validation half is
    unseen by the model, as the test recording is in the outer loop; the recording is too
    short for more folds at H = 50). A setting is *safe* if its worst 2 s window is at most
    :data:`WORST_OK` × cv in every inner fold at every H; the chosen one is the safe setting
    with the lowest mean RMSE ratio to cv over the folds and horizons (if none is safe: the
    lowest largest worst window). One setting for all horizons, as shipped.

    Returns ``(setting, scores)``; ``scores`` maps the index into ``grid`` to
    ``(mean ratio, largest worst window)``."""
    dt = 1.0 / rate
    grid = mix_grid() if grid is None else grid
    w = int(round(2.0 * rate))
    per = {i: [] for i in range(len(grid))}
    for pos, frc in train_recs:
        h = len(pos) // 2
        halves = [(pos[:h], frc[:h]), (pos[h:], frc[h:])]
        for k in (0, 1):
            (pf, ff), (pv, fv) = halves[k], halves[1 - k]
            model = fit_direct([(pf, ff)], dt, horizons=horizons)
            for H in horizons:
                e_cv = online_protocol(make_predictor("cv", H, dt=dt), pv, fv)["error"]
                c2 = np.sum(e_cv**2, axis=1)
                for i, g in enumerate(grid):
                    per[i].append(_ratios("mix", H, dt, pv, fv, c2, w, model=model, **g)[:2])
    scores = {i: (float(np.mean([r for r, _ in v])), float(max(x for _, x in v)))
              for i, v in per.items()}
    safe = [i for i, (_, x) in scores.items() if x <= WORST_OK]
    best = (min(safe, key=lambda i: scores[i][0]) if safe
            else min(scores, key=lambda i: scores[i][1]))
    return grid[best], scores


def score_lines(train_recs: list, rate: float, horizons=HORIZONS, top: int = 5) -> list:
    """The ``top`` settings of :func:`select_mix` on ``train_recs`` (safe ones first, then by
    mean ratio) and the first shipped setting (eta 2, memory 2 s, all), as text lines."""
    grid = mix_grid()
    _, sc = select_mix(train_recs, rate, horizons, grid)
    order = sorted(sc, key=lambda i: (sc[i][1] > WORST_OK, sc[i][0]))
    old = grid.index({"eta": 2.0, "memory": 2.0, "experts": "all"})
    out = []
    for i in order[:top] + ([old] if old not in order[:top] else []):
        g = grid[i]
        tag = "  (the first shipped setting)" if i == old else ""
        out.append(f"  rank {order.index(i) + 1:2d}: eta {g['eta']:g}, memory {g['memory']:g} s, "
                   f"{g['experts']}: mean ratio {sc[i][0]:.3f}, largest worst window "
                   f"{sc[i][1]:.3f}{tag}")
    return out


def evaluate(recs: dict, rate: float, methods=METHODS, horizons=HORIZONS,
             guard: bool = True, nested: bool = True, chosen: dict | None = None) -> dict:
    """``{(method, H, test): (ratio, worst_window_ratio, rmse_m)}`` (see module docstring);
    with ``nested`` (and ``mix`` in ``methods``) ``mix`` is the nested selection and ``mix
    (shipped)`` the shipped defaults; ``chosen`` (a dict) receives ``{test: setting}``."""
    chosen = {} if chosen is None else chosen
    dt = 1.0 / rate
    names = list(recs)
    out = {}
    for test in names:
        train = [n for n in names if n != test]
        model = fit_direct([(recs[n].position, recs[n].force) for n in train], dt,
                           horizons=horizons)
        te = recs[test]
        if nested and "mix" in methods:
            setting, _ = select_mix([(recs[n].position, recs[n].force) for n in train], rate,
                                    horizons)
            chosen[test] = setting
        for H in horizons:
            e_cv = online_protocol(make_predictor("cv", H, dt=dt), te.position,
                                   te.force)["error"]
            c2 = np.sum(e_cv**2, axis=1)
            w = int(round(2.0 * rate))
            for m in methods:
                kw = {"model": model} if m in ("direct", "mix") else {}
                if m in GUARDED and not guard:
                    kw["guard"] = False
                key = m
                if m == "mix" and nested:
                    out[("mix (shipped)", H, test)] = _ratios(m, H, dt, te.position, te.force,
                                                              c2, w, **kw)
                    kw.update(chosen[test])
                with np.errstate(all="ignore"):
                    out[(key, H, test)] = _ratios(m, H, dt, te.position, te.force, c2, w, **kw)
    return out


def table(res: dict, tests, methods=METHODS, horizons=HORIZONS) -> str:
    """Markdown: ratio to cv (worst 2 s window) per test recording and H."""
    head = " | ".join(f"H={H} test {t}" for H in horizons for t in tests)
    lines = [f"| method | {head} |", "|---|" + "---|" * (len(horizons) * len(tests))]
    rows = list(methods) + [m for m in ("mix (shipped)",) if (m, horizons[0], tests[0]) in res]
    for m in rows:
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
    ap.add_argument("--no-nested", action="store_true",
                    help="mix with its shipped defaults only (no nested selection)")
    ap.add_argument("--select-all", action="store_true",
                    help="also: the nested selection run on both recordings (what to ship)")
    ap.add_argument("--scores", action="store_true",
                    help="also: the nested selection's best inner scores per test recording")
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
    chosen = {}
    res = evaluate(recs, args.rate, horizons=hs, guard=not args.guard_off,
                   nested=not args.no_nested, chosen=chosen)
    print(f"Leave-one-out, {args.rate:g} Hz, 3-D RMSE / cv's (worst 2 s window of the ratio); "
          "direct/mix trained on the other recording, every other method as shipped"
          + (" (arx, arx-online, minjerk without the cv fallback)" if args.guard_off else "")
          + ":\n")
    print(table(res, list(recs), horizons=hs))
    if chosen:
        print()
    for t, g in chosen.items():
        print(f"mix (nested), test {t}: chosen on the other recording alone: eta = "
              f"{g['eta']:g}, memory = {g['memory']:g} s, experts = {g['experts']}")
    if chosen:
        print("(`mix (shipped)`: the shipped defaults, chosen with both recordings seen: "
              "not an honest estimate)")
    if args.scores:
        for t in recs:
            tr = [(r.position, r.force) for k, r in recs.items() if k != t]
            print(f"\nInner scores for test {t} (selected on the other recording's halves):")
            print("\n".join(score_lines(tr, args.rate, hs)))
    if args.select_all:
        g, _ = select_mix([(r.position, r.force) for r in recs.values()], args.rate, hs)
        print(f"\nThe same selection on both recordings (for the shipped default): eta = "
              f"{g['eta']:g}, memory = {g['memory']:g} s, experts = {g['experts']}")
        if args.scores:
            print("\n".join(score_lines([(r.position, r.force) for r in recs.values()],
                                         args.rate, hs)))
    if args.simulated:
        print("\nShipped default model (trained on simulated runs, seed 0) on 6 unseen simulated "
              "runs (seed 1), 500 Hz, ratio to cv (worst 2 s window), shipped defaults:\n")
        print(simulated_check())
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
