"""``cocarry experiment impedance``: thesis Tables 3.6–3.7 and estimate vs truth on a grid.

1. Table 3.6 — IEFD on the thesis' minimum-jerk trajectories mjt1–4 with ``F = 1 kg · a``, in the
   thesis' version (``cost='thesis'``) and ours, with the eq. 3.34 validation error.
2. Table 3.7 — the same on the thesis' physical recordings (when ``../shared`` is present).
3. The grid the thesis could not make: ≥ 20 simulated humans (Latin hypercube, log-uniform over
   M 0.5–2.5 kg, D 5–60 N·s/m, K 100–1500 N/m), each leading an admittance robot through a
   minimum-jerk reach with the default probe from motion onset and the UR10e's measured sensor
   noise plus drift. Every method's estimate against the truth, a step change in stiffness
   (K doubles at t = 5 s) for the online estimator, and a sweep of probe bands/amplitudes the
   estimators are not told about.

Writes ``report.md``, ``results.json`` and figures to ``--out``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..outputs import make_folder, write_json, write_text

NAME = "impedance"
HELP = "IEFD on thesis data (Tables 3.6-3.7) and every estimator vs ground truth on a grid"

ONSET = 1.0
DURATION = 8.0
STEP_AT = 5.0


def add_arguments(parser):
    parser.add_argument("--out", default="runs/experiments/impedance")
    parser.add_argument("--humans", type=int, default=24, help="grid size (>= 20 for the table)")
    parser.add_argument("--rate", type=float, default=500.0,
                        help="sample rate assumed for the thesis recordings [Hz]")
    parser.add_argument("--shared", default=None,
                        help="folder with the thesis data (default: ../shared beside the repo)")
    parser.add_argument("--quick", action="store_true", help="skip the probe sweep")


def grid(n: int, seed: int = 0) -> np.ndarray:
    """``(n, 3)`` humans (M, D, K): a Latin hypercube, log-uniform over the supported ranges."""
    from scipy.stats import qmc

    from ..human import RANGES

    lo = np.log([RANGES[k][0] for k in ("mass", "damping", "stiffness")])
    hi = np.log([RANGES[k][1] for k in ("mass", "damping", "stiffness")])
    u = qmc.LatinHypercube(3, seed=seed).random(n)
    return np.exp(lo + u * (hi - lo))


def simulate(M, D, K, seed, *, step=False, probe_kw=None, probe=True):
    """One simulated human reaching from the origin in a seeded random direction."""
    from ..human import HumanArm, ParameterChange, simulate_interaction, task_intention
    from ..impedance import Probe
    from ..trajectories import SensorNoise

    rng = np.random.default_rng(1000 + seed)
    d = rng.standard_normal(3)
    goal = 0.35 * d / np.linalg.norm(d)
    intent = task_intention([0, 0, 0], goal, ONSET, 2.0, DURATION)
    changes = [ParameterChange(STEP_AT, stiffness=2 * K)] if step else []
    arm = HumanArm(M, D, K, intention=intent, changes=changes,
                   noise=SensorNoise(drift_std=0.05, seed=seed))
    pr = Probe(start=ONSET, seed=seed, **(probe_kw or {})) if probe else None
    return simulate_interaction(arm, DURATION, probe=pr, seed=seed)


def _rel(est, truth):
    est = np.asarray(est, float)
    return float(np.max(np.abs(est / truth - 1))) if np.all(np.isfinite(est)) else np.inf


def run_grid(n: int) -> dict:
    from ..impedance import estimate

    rows = []
    for i, (M, D, K) in enumerate(grid(n)):
        tr = simulate(M, D, K, i)
        row = {"M": M, "D": D, "K": K}
        on = estimate(tr, "online")
        e2 = on.at(ONSET + 2.0)
        row["online_2s"] = {"K": e2.stiffness.tolist(), "D": e2.damping.tolist(),
                            "M": e2.mass.tolist()}
        row["online"] = {"K": on.final.stiffness.tolist(), "D": on.final.damping.tolist(),
                         "M": on.final.mass.tolist(),
                         "K_std": on.final.stiffness_std.tolist()}
        for m in ("iefd", "iefd5"):
            fin = estimate(tr, m, track=False).final
            row[m] = {"K": fin.stiffness.tolist(), "D": fin.damping.tolist(),
                      "M": fin.mass.tolist()}
        b = estimate(tr, "bayes").final
        row["bayes"] = {"K": b.stiffness.tolist(), "K_std": b.stiffness_std.tolist()}
        vd = estimate(tr, "variable-damping")
        row["variable-damping"] = {"D_median": np.median(vd.damping, axis=0).tolist(),
                                   "D_min": vd.damping.min(axis=0).tolist(),
                                   "D_max": vd.damping.max(axis=0).tolist()}
        # step change: K doubles at STEP_AT
        trs = simulate(M, D, K, i, step=True)
        ons = estimate(trs, "online")
        row["step"] = {"K_1s_after": ons.at(STEP_AT + 1.0).stiffness.tolist(),
                       "K_std_1s_after": ons.at(STEP_AT + 1.0).stiffness_std.tolist(),
                       "K_before": ons.at(STEP_AT - 0.01).stiffness.tolist(),
                       "settle_time": _settle_time(ons, 2 * K, 0.10)}
        for key in ("online_2s", "online", "iefd", "iefd5"):
            row[key]["errK"] = _rel(row[key]["K"], K)
            row[key]["errD"] = _rel(row[key]["D"], D)
            row[key]["errM"] = _rel(row[key]["M"], M)
        row["bayes"]["errK"] = _rel(row["bayes"]["K"], K)
        row["step"]["errK"] = _rel(row["step"]["K_1s_after"], 2 * K)
        rows.append(row)
        print(f"  human {i + 1:2d}/{n}: M={M:.2f} D={D:.1f} K={K:.0f}  online@2s "
              f"K {row['online_2s']['errK']:.1%} D {row['online_2s']['errD']:.1%}  iefd K "
              f"{row['iefd']['errK']:.1%}  step {row['step']['errK']:.1%}", flush=True)
    return {"rows": rows}


def _settle_time(track, k_new, tol):
    """Seconds after STEP_AT until every axis stays within ``tol`` of ``k_new``."""
    k = track.stiffness
    t = track.t
    ok = np.all(np.abs(k / k_new - 1) <= tol, axis=1) & (t >= STEP_AT)
    bad = np.flatnonzero(~ok & (t >= STEP_AT))
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(t) - 1:
        return None
    return float(t[bad[-1] + 1] - STEP_AT)


def run_sweep() -> list[dict]:
    """Probe bands/amplitudes unknown to the estimators (three humans)."""
    from ..impedance import estimate

    humans = [(1.0, 20.0, 500.0), (2.5, 10.0, 150.0), (0.6, 50.0, 1400.0)]
    out = []
    for band in ((3, 5), (3, 10), (5, 12), (10, 20), (15, 20), (3, 20)):
        for amp in (0.002, 0.005):
            for kind in ("multisine", "chirp"):
                errs = {"online": [], "iefd": []}
                nulls = {"online": [0, 0, 0], "iefd": [0, 0, 0]}
                for h, (M, D, K) in enumerate(humans):
                    tr = simulate(M, D, K, 50 + h, probe_kw={"band": band, "amplitude": amp,
                                                            "kind": kind})
                    for m in errs:
                        fin = estimate(tr, m, **({"track": False} if m == "iefd" else {})).final
                        e = []
                        for q, (v, tv) in enumerate(((fin.stiffness, K), (fin.damping, D),
                                                     (fin.mass, M))):
                            ok = np.isfinite(v)
                            nulls[m][q] += int((~ok).sum())
                            # error over the reported (determined) axes; nulls counted apart
                            e.append(float(np.max(np.abs(v[ok] / tv - 1))) if ok.any() else 0.0)
                        errs[m].append(e)
                out.append({"band": list(band), "amplitude": amp, "kind": kind,
                            **{m: np.array(v).tolist() for m, v in errs.items()},
                            "nulls": nulls})
    return out


def run_thesis(shared: Path, rate: float) -> dict:
    from ..impedance import iefd
    from ..impedance.iefd import validate
    from ..trajectories import read_thesis_recording, thesis_trajectory

    res = {"mjt": {}, "physical": {}}
    for name in ("mjt1", "mjt2", "mjt3", "mjt4"):
        tr = thesis_trajectory(name, mass=1.0)
        res["mjt"][name] = _thesis_case(tr, iefd, validate)
    for k in (1, 2):
        p = shared / "data" / "thesis" / f"physical_traj_{k}.csv"
        if p.exists():
            res["physical"][f"physical_traj_{k}"] = _thesis_case(
                read_thesis_recording(p, rate), iefd, validate)
    # the thesis' fit on data that do contain the arm's impedance (simulated human, probe)
    res["simulated"] = {"truth": {"M": 1.0, "D": 20.0, "K": 500.0},
                        **_thesis_case_human(iefd)}
    return res


def _thesis_case_human(iefd):
    tr = simulate(1.0, 20.0, 500.0, 99)
    out = {}
    for cost in ("thesis", "relative"):
        fits = iefd(tr, cost=cost)
        out[cost] = [{"M": float(f.mass), "D": float(f.damping), "K": float(f.stiffness),
                      **f.info} for f in fits]
    return out


def _thesis_case(tr, iefd, validate):
    from ..impedance.iefd import time_domain_fit

    out = {"ls": time_domain_fit(tr, sign="applied").tolist()}
    for cost in ("thesis", "relative"):
        # ours on the thesis' data: every bin (there is no probe), F applied to the mass
        kw = {} if cost == "thesis" else {"f_min": 0.0, "sign": "applied"}
        fits = iefd(tr, cost=cost, **kw)
        out[cost] = [None if f is None else
                     {"M": float(f.mass), "D": float(f.damping), "K": float(f.stiffness),
                      "n_bins": f.n_bins, **f.info} for f in fits]
        fexp = validate(tr, fits, thesis=True)
        err = []
        for j in range(3):
            if fits[j] is None or not np.all(np.isfinite(fexp[:, j])):
                err.append(None)
                continue
            f = tr.force[:, j] - tr.force[:, j].mean()
            g = fexp[:, j] - fexp[:, j].mean()
            err.append(float(np.sqrt(np.mean((f - g) ** 2)) / max(np.std(f), 1e-12)))
        out[cost + "_validation_nrmse"] = err
    return out


def _fmt(v, nd=3):
    if v is None:
        return "NaN"
    if not np.isfinite(v):
        return "fail"
    return f"{v:.{nd}g}"


def _pct(v):
    return "fail" if v is None or not np.isfinite(v) else f"{100 * v:.1f} %"


def write_report(out: Path, results: dict, command: str) -> Path:
    lines = ["# Impedance estimation: thesis reproduction and ground truth", "",
             f"Made by `{command}` ({results['elapsed_s']:.0f} s).", ""]
    th = results.get("thesis")
    if th:
        for key, title in (("mjt", "Table 3.6 — IEFD on mjt1–4 (F = 1 kg · a; truth M = 1, "
                                   "D = 0, K = 0)"),
                           ("physical", "Table 3.7 — IEFD on the physical recordings "
                                        f"(rate assumed {results['rate']:g} Hz)")):
            if not th[key]:
                lines += [f"## {title}", "", "(thesis data not found)", ""]
                continue
            lines += [f"## {title}", "",
                      "Thesis = Algorithm 2 as published (`cost='thesis'`: MATLAB-default "
                      "spectra, eq. 3.30 absolute error, bounded SLSQP from (1, 1, 1)); it. = "
                      "optimiser iterations, cost₀ = eq. 3.30 at the start guess; NRMSE = "
                      "error of the eq. 3.34 validation relative to the force's std. IEFD-ours "
                      "= our fit on every bin (no probe in these data). LS = time-domain least "
                      "squares F ≈ M ẍ + D ẋ + K x: what the data contain.", "",
                      "| trajectory | axis | thesis M | thesis D | thesis K | it. | cost₀ | "
                      "eq.3.34 NRMSE | IEFD-ours M | D | K | LS M | LS D | LS K |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
            for name, case in th[key].items():
                for j, ax in enumerate("xyz"):
                    a, b = case["thesis"][j], case["relative"][j]
                    val = case["thesis_validation_nrmse"][j]
                    if a is None:
                        lines.append(f"| {name} | {ax} | NaN | NaN | NaN | – | – | – | NaN | "
                                     "NaN | NaN | NaN | NaN | NaN |")
                        continue
                    ls = case["ls"][j]
                    lines.append(f"| {name} | {ax} | {_fmt(a['M'])} | {_fmt(a['D'])} | "
                                 f"{_fmt(a['K'])} | {a['iterations']} | {a['cost_start']:.2g} | "
                                 f"{_fmt(val, 2)} | {_fmt(b['M'])} | "
                                 f"{_fmt(b['D'])} | {_fmt(b['K'])} | {ls[0]:.3g} | {ls[1]:.3g} | "
                                 f"{ls[2]:.3g} |")
            lines.append("")
        sim = th.get("simulated")
        if sim:
            lines += ["## The thesis' fit on data that contain an impedance", "",
                      "Simulated human M = 1 kg, D = 20 N·s/m, K = 500 N/m with the default "
                      "probe and UR10e noise (the sign of its H is that of the force the human "
                      "applies, so the thesis' positive-parameter model cannot even represent "
                      "it; ours fits −F/X).", "",
                      "| fit | axis | M | D | K | it. |", "|---|---|---|---|---|---|"]
            for cost in ("thesis", "relative"):
                for j, ax in enumerate("xyz"):
                    f = sim[cost][j]
                    lines.append(f"| {cost} | {ax} | {_fmt(f['M'])} | {_fmt(f['D'])} | "
                                 f"{_fmt(f['K'])} | {f.get('iterations', '–')} |")
            lines.append("")
    rows = results["grid"]["rows"]
    lines += [f"## Estimate vs truth, {len(rows)} simulated humans",
              "",
              "Relative error, worst of the three axes. Online at 2 s after motion onset and at "
              "the end (7 s after onset); IEFD/IEFD5 on the whole record; Bayes final; step = "
              "online 1 s after K doubles (t = 5 s).", "",
              "| # | M | D | K | online@2s K | D | M | online end K | D | iefd K | D | M | "
              "iefd5 K | D | bayes K (est) | step K err | settle 10 % [s] |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows):
        st = r["step"]["settle_time"]
        lines.append(
            f"| {i + 1} | {r['M']:.2f} | {r['D']:.1f} | {r['K']:.0f} | "
            f"{_pct(r['online_2s']['errK'])} | {_pct(r['online_2s']['errD'])} | "
            f"{_pct(r['online_2s']['errM'])} | {_pct(r['online']['errK'])} | "
            f"{_pct(r['online']['errD'])} | {_pct(r['iefd']['errK'])} | "
            f"{_pct(r['iefd']['errD'])} | {_pct(r['iefd']['errM'])} | "
            f"{_pct(r['iefd5']['errK'])} | {_pct(r['iefd5']['errD'])} | "
            f"{np.mean(r['bayes']['K']):.0f} | {_pct(r['step']['errK'])} | "
            f"{'never' if st is None else f'{st:.2f}'} |")
    lines += ["", "| method | quantity | median error | worst error |", "|---|---|---|---|"]
    for key, label in (("online_2s", "online @ onset + 2 s"), ("online", "online, end"),
                       ("iefd", "iefd"), ("iefd5", "iefd5")):
        for q in ("K", "D", "M"):
            e = np.array([r[key][f"err{q}"] for r in rows])
            lines.append(f"| {label} | {q} | {_pct(np.median(e))} | {_pct(e.max())} |")
    e = np.array([r["bayes"]["errK"] for r in rows])
    lines.append(f"| bayes | K | {_pct(np.median(e))} | {_pct(e.max())} |")
    e = np.array([r["step"]["errK"] for r in rows])
    lines.append(f"| online, 1 s after K doubles | K | {_pct(np.median(e))} | {_pct(e.max())} |")
    worst = int(np.argmax(e))
    sd = np.array([r["step"]["K_std_1s_after"] for r in rows]) / np.array(
        [2 * r["K"] for r in rows])[:, None]
    lines += ["", f"Reported std of K 1 s after the step, relative to the new K: median "
                  f"{_pct(np.median(sd))}; for the worst human (#{worst + 1}) "
                  f"{', '.join(_pct(v) for v in sd[worst])} (x, y, z)."]
    st = [r["step"]["settle_time"] for r in rows]
    st_ok = [s for s in st if s is not None]
    lines += ["", f"Settling (every axis within 10 % of the new K for good): median "
              f"{np.median(st_ok) if st_ok else float('nan'):.2f} s, worst "
              f"{max(st_ok) if st_ok else float('nan'):.2f} s, never settled: "
              f"{sum(s is None for s in st)} of {len(st)}.", "",
              "Variable damping is not an estimator: its damping follows the user intent ẋẍ "
              "within [b_lb + b_c, b_ub + b_c] = [−20, 60] N·s/m; median over the record per "
              "human is in `results.json`.", ""]
    sweep = results.get("sweep")
    if sweep:
        lines += ["## Probe band and amplitude not told to the estimators", "",
                  "Three humans (1 kg/20/500, 2.5 kg/10/150, 0.6 kg/50/1400); default settings; "
                  "worst relative error over the humans and the axes whose value is reported, "
                  "whole record; (n) = number of the 9 human-axes refused as undetermined "
                  "(null + reason: std > 10 % of the value, including a 0.5 % systematic "
                  "error of |Z| propagated through the term's share).", "",
                  "| band [Hz] | amplitude | kind | online K | online D | online M | iefd K | "
                  "iefd D | iefd M |", "|---|---|---|---|---|---|---|---|---|"]
        for s in sweep:
            cells = []
            for m in ("online", "iefd"):
                a = np.array(s[m])
                for q in range(3):
                    nn = s["nulls"][m][q]
                    cells.append(_pct(a[:, q].max()) + (f" ({nn})" if nn else ""))
            lines.append(f"| {s['band'][0]}–{s['band'][1]} | {1000 * s['amplitude']:.0f} mm | "
                         f"{s['kind']} | " + " | ".join(cells) + " |")
        lines.append("")
    p = out / "report.md"
    write_text(p, "\n".join(lines) + "\n")
    return p


def plot_step(out: Path) -> Path:
    from ..impedance import estimate
    from ..plotting import AXIS_COLORS, plt, save

    M, D, K = 1.2, 25.0, 400.0
    tr = simulate(M, D, K, 7, step=True)
    on = estimate(tr, "online")
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    truth = {"stiffness": np.where(on.t < STEP_AT, K, 2 * K), "damping": np.full_like(on.t, D),
             "mass": np.full_like(on.t, M)}
    for ax, n in zip(axes, ("stiffness", "damping", "mass"), strict=True):
        v, s = getattr(on, n), getattr(on, n + "_std")
        for j in range(3):
            ax.plot(on.t, v[:, j], color=AXIS_COLORS[j], lw=1, label="xyz"[j])
            ax.fill_between(on.t, v[:, j] - s[:, j], v[:, j] + s[:, j], color=AXIS_COLORS[j],
                            alpha=0.15, lw=0)
        ax.plot(on.t, truth[n], "k--", lw=1.2, label="truth")
        ax.axvline(ONSET, color="0.5", lw=0.8)
        ax.set_ylabel(n)
        ax.grid(alpha=0.3)
        lo, hi = truth[n].min(), truth[n].max()
        ax.set_ylim(0, 1.6 * hi if hi > 0 else 1)
        del lo
    axes[0].legend(ncol=4, loc="upper left")
    axes[-1].set_xlabel("time [s] (motion and probe start at 1 s; K doubles at 5 s)")
    fig.suptitle("online estimator vs truth (UR10e sensor noise, 4 mm probe 3–10 Hz)")
    return save(fig, out / "online_step.png")


def run(args) -> int:
    out = Path(args.out)
    make_folder(out)
    if args.humans < 1:
        raise ValueError("--humans: must be >= 1")
    t0 = time.perf_counter()
    shared = Path(args.shared) if args.shared else Path(__file__).resolve().parents[3].parent \
        / "shared"
    results = {"rate": args.rate}
    print("thesis tables 3.6-3.7 ...", flush=True)
    results["thesis"] = run_thesis(shared, args.rate)
    print(f"grid of {args.humans} humans ...", flush=True)
    results["grid"] = run_grid(args.humans)
    if not args.quick:
        print("probe sweep ...", flush=True)
        results["sweep"] = run_sweep()
    plot_step(out)
    results["elapsed_s"] = time.perf_counter() - t0
    cmd = "cocarry experiment impedance" + (f" --humans {args.humans}"
                                            if args.humans != 24 else "") + \
        (" --quick" if args.quick else "")
    write_json(out / "results.json", results, indent=1)
    rep = write_report(out, results, cmd)
    print(f"impedance: wrote {rep}, results.json, online_step.png in {results['elapsed_s']:.0f} s")
    return 0
