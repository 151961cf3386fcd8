"""``cocarry experiment thesis-prediction``: thesis Tables 3.2–3.4 and the online comparison.

1. **Thesis protocol** (Algorithm 1) on mjt1–4, force = 1 kg × acceleration, L ∈ {20, 50, 75,
   100, 150}: the thesis' published errors (package data) beside our ``arx-thesis`` and our best
   thesis-protocol predictor ``arx`` (and ``narx``, the shipped network, force × 5 since it was
   trained at 5 kg). Max / end / mean error per axis, as Tables 3.2 / 3.3 / 3.4. ``arx-thesis``
   is shown under Algorithm 1's loop as printed (``thesis_protocol_literal``, which reproduces
   the thesis) and as intended (``thesis_protocol``), followed by a table scoring hypotheses
   for the thesis' centimetre errors (``--hypotheses`` writes only that table).
2. **NARX closed loop** on mjt1–4 at 5 kg (the thesis' NARX test): RMSE per axis.
3. **Online H-step protocol**, H ∈ {10, 20, 50} samples, every method:
   a. mjt1–4 at 500 Hz, force = 5 kg × a + the measured UR10e sensor noise (seeded);
   b. the real recordings physical_traj_1/2 (base-frame force, 50 Hz assumed — horizons are in
      samples), leave-one-out: every method's settings are chosen on one recording from a small
      grid and the other recording is the test; the learned ``narx`` is trained on the
      training recording. Never tuned on the test recording.

Writes ``report.md`` and PNG figures into ``--out``.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np

from ..outputs import make_folder, write_text

NAME = "thesis-prediction"
HELP = "thesis Tables 3.2-3.4 (ARX) side by side with ours, NARX closed loop, online H-step table"

HORIZONS = (10, 20, 50)

# Small tuning grids for the leave-one-out protocol on the real recordings (chosen on the
# training recording only).
GRIDS = {
    "hold": [{}],
    "cv": [{"window": w} for w in (1, 2, 3, 5)],
    "arx-thesis": [{"window": w, "refit": 10} for w in (60, 120)],
    "arx": [{"window": w, "refit": 10} for w in (60, 120)],
    "arx-online": [{"lam": lam, "na": na, "nb": 2} for lam, na in
                   itertools.product((0.98, 0.99, 0.995), (1, 2))]
    + [{"lam": lam, "na": 1, "nb": 12, "nk": 0} for lam in (0.995, 0.999)]
    + [{"lam": lam, "na": na, "nb": 2, "coupled": True} for lam, na in ((0.999, 1), (0.995, 2))],
    "sbl": [{"lam": lam} for lam in (0.99, 0.995, 0.999)]
    + [{"lam": 0.999, "n": 1, "q": 1}, {"lam": 0.999, "refit": 1, "iters": 3}],
    "minjerk": [{"window": w, "points": 20} for w in (0.6, 1.0, 1.6)],
    "narx": [{}],
    "direct": [{}],     # trained on the training recording (fit_direct: ridge by CV inside it)
    "mix": [{}],
}


def add_arguments(parser):
    parser.add_argument("--out", default="runs/thesis-prediction", help="output folder")
    parser.add_argument("--data", default=None,
                        help="folder with physical_traj_1.csv/_2.csv (default ../shared/data/"
                             "thesis beside the repo; skipped when absent)")
    parser.add_argument("--rate", type=float, default=50.0,
                        help="assumed sample rate of the real recordings [Hz] (default 50)")
    parser.add_argument("--quick", action="store_true",
                        help="online mjt table on mjt1 and mjt2 only (faster)")
    parser.add_argument("--hypotheses", action="store_true",
                        help="only the table of hypotheses for the thesis' centimetre ARX "
                             "errors (writes hypotheses.md, ~20 s)")


def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return "diverged"
    if v == 0:
        return "0"
    return f"{v:.4f}" if 1e-3 <= abs(v) < 1e3 else f"{v:.1e}"


def thesis_tables_run(lengths, trajectories=("mjt1", "mjt2", "mjt3", "mjt4")):
    """Run arx-thesis, arx and narx under the thesis protocol; returns nested results."""
    from ..intention import batch_model, thesis_protocol, thesis_protocol_literal
    from ..trajectories import thesis_trajectory

    out = {}
    for name in trajectories:
        tr = thesis_trajectory(name, mass=1.0)
        for method, settings in (("arx-thesis", {}), ("arx", {}), ("narx", {"force_gain": 5.0})):
            for L in lengths:
                model = batch_model(method, **settings)
                with np.errstate(all="ignore"):
                    res = thesis_protocol(model, tr.position, tr.force, L)
                out[(name, method, L)] = res
        for L in lengths:  # the thesis' loop as printed (reproduces its tables)
            with np.errstate(all="ignore"):
                out[(name, "arx-thesis-literal", L)] = thesis_protocol_literal(
                    batch_model("arx-thesis"), tr.position, tr.force, L)
    return out


def _agreement(results, thesis, method, lengths):
    """How well ``method`` reproduces the thesis' non-zero cells of Tables 3.2–3.4: median
    |log10(ours / thesis)|, fractions within 2× and 10×, sign agreement, largest |ours| on the
    thesis' zero cells, diverged runs."""
    logs, signs, zero = [], [], 0.0
    for kind, key in (("max_error", "max_abs_error"), ("end_error", "end_error"),
                      ("mean_error", "mean_error")):
        for name in ("mjt1", "mjt2", "mjt3", "mjt4"):
            for ax in "xyz":
                for L in lengths:
                    th = thesis[kind][name][ax][str(L)]
                    v = results[(name, method, L)]["stats"][ax][key]
                    if th == 0:
                        zero = max(zero, abs(v))
                        continue
                    logs.append(abs(np.log10(max(abs(v), 1e-300) / abs(th)))
                                if np.isfinite(v) else np.inf)
                    signs.append(np.sign(v) == np.sign(th))
    logs = np.asarray(logs)
    n_div = sum(results[(n, method, L)]["diverged"] for n in ("mjt1", "mjt2", "mjt3", "mjt4")
                for L in lengths)
    return {"median_log10": float(np.median(logs)), "within_2x": float(np.mean(logs < np.log10(2))),
            "within_10x": float(np.mean(logs < 1)), "sign": float(np.mean(signs)),
            "zero_cells": zero, "diverged": int(n_div), "cells": int(len(logs))}


def _hypotheses():
    """Candidate explanations of the thesis' centimetre ARX errors: ``{key: (text, run)}`` with
    ``run(trajectory, L)`` -> a thesis-protocol result of the na=5, nb=1, nk=1 ARX."""
    from ..intention import ARXSpec, batch_model, thesis_protocol, thesis_protocol_literal
    from ..intention.arx import BatchARX, fit_arx

    class ZeroInitialCondition(BatchARX):
        """MATLAB ``arx`` with ``InitialCondition = 'zero'``: the na (nk) samples before the
        data are taken as 0, so the first rows of the regression are kept with zero-padded
        regressors."""

        def fit(self, y, u):
            pad = max(self.spec.na, self.spec.nk + self.spec.nb - 1)
            out = []
            for i in range(y.shape[1]):
                full = fit_arx(np.r_[np.zeros(pad), y[:, i]], np.r_[np.zeros(pad), u[:, i]],
                               self.spec)
                out.append(full)
            return out

    def clean(tr, L):
        return thesis_protocol(batch_model("arx-thesis"), tr.position, tr.force, L)

    def zero_ic(tr, L):
        return thesis_protocol(ZeroInitialCondition(ARXSpec(5, 1, 1)), tr.position, tr.force, L)

    def f_lags_p(tr, L):
        lagged = np.vstack([tr.force[:1], tr.force[:-1]])  # the force paired with y(t) is f(t−1)
        return thesis_protocol(batch_model("arx-thesis"), tr.position, lagged, L)

    def constant_start(tr, L):
        pos = tr.position.copy()
        pos[:L] = pos[0]  # p = the start position for all min_p start samples
        res = thesis_protocol(batch_model("arx-thesis"), pos, tr.force, L)
        return _restat(res, tr.position, L)

    def numeric_acc(tr, L):
        acc = np.gradient(np.gradient(tr.position, tr.dt, axis=0), tr.dt, axis=0)
        return thesis_protocol(batch_model("arx-thesis"), tr.position, 1.0 * acc, L)

    def numeric_acc_diff(tr, L):
        acc = np.vstack([np.zeros((2, 3)), np.diff(tr.position, 2, axis=0) / tr.dt**2])
        return thesis_protocol(batch_model("arx-thesis"), tr.position, 1.0 * acc, L)

    def literal(tr, L, **kw):
        return thesis_protocol_literal(batch_model("arx-thesis"), tr.position, tr.force, L, **kw)

    def literal_constant(tr, L):
        pos = tr.position.copy()
        pos[: L + 1] = pos[0]
        res = thesis_protocol_literal(batch_model("arx-thesis"), pos, tr.force, L)
        return _restat(res, tr.position, L + 1)

    return {
        "clean": ("Algorithm 1 as intended (our faithful default)", clean),
        "zero-ic": ("`arx` InitialCondition 'zero' (zero-padded first na rows)", zero_ic),
        "f-lags-p": ("force list lags the position list by one sample", f_lags_p),
        "const-start": ("start prediction p = constant start position (min_p samples)",
                        constant_start),
        "acc-gradient": ("force = 1 kg × gradient(gradient(x))/dt² (numerical)", numeric_acc),
        "acc-diff": ("force = 1 kg × [0; 0; diff(x, 2)]/dt² (numerical, lags 1)",
                     numeric_acc_diff),
        "literal": ("**Algorithm 1 loop as printed** (start forces reused, 1 force per block "
                    "dropped)", literal),
        "literal-no-reuse": ("as printed, but the start forces not reused",
                             lambda tr, L: literal(tr, L, reuse_start_forces=False)),
        "literal-no-drop": ("as printed, but no force dropped at a forecast",
                            lambda tr, L: literal(tr, L, drop_force_at_forecast=False)),
        "literal-const-start": ("as printed, with p = constant start position",
                                literal_constant),
    }


def _restat(res, truth, start):
    """Recompute the errors of ``res`` against the true positions (used when the start was
    replaced by a constant)."""
    from ..intention.protocols import _evaluate

    return _evaluate(truth, res["prediction"], start, 0.0, 1)


def hypotheses_md(lengths) -> list[str]:
    """Markdown table: each hypothesis run on mjt1–4 × ``lengths``, scored against the thesis."""
    from ..intention import thesis_tables
    from ..trajectories import thesis_trajectory

    thesis = thesis_tables()
    trs = {n: thesis_trajectory(n, mass=1.0) for n in ("mjt1", "mjt2", "mjt3", "mjt4")}
    md = ["Hypotheses for the thesis' centimetre ARX errors (na=5, nb=1, nk=1, mjt1–4, 1 kg, "
          f"L ∈ {{{', '.join(map(str, lengths))}}}). Scored over the "
          "non-zero cells of Tables 3.2–3.4: median |log10(ours/thesis)| (0 = equal), share of "
          "cells within 2× and 10×, sign agreement; largest |error| on the thesis' zero cells; "
          "diverged runs (of 20). Last columns: mjt1 x max error, thesis "
          + " / ".join(_fmt(thesis["max_error"]["mjt1"]["x"][str(L)]) for L in lengths) + ".",
          "", r"| hypothesis | median \|log10\| | ≤2× | ≤10× | sign | zero cells | diverged | "
          "mjt1 x max [m] |", "|---|---|---|---|---|---|---|---|"]
    for key, (text, fn) in _hypotheses().items():
        res = {}
        for name, tr in trs.items():
            for L in lengths:
                with np.errstate(all="ignore"):
                    res[(name, key, L)] = fn(tr, L)
        a = _agreement(res, thesis, key, lengths)
        mjt1 = " / ".join(_fmt(res[("mjt1", key, L)]["stats"]["x"]["max_abs_error"])
                          for L in lengths)
        md.append(f"| `{key}`: {text} | {a['median_log10']:.2f} | {100 * a['within_2x']:.0f} % | "
                  f"{100 * a['within_10x']:.0f} % | {100 * a['sign']:.0f} % | "
                  f"{_fmt(a['zero_cells'])} | {a['diverged']} | {mjt1} |")
    md.append("")
    return md


def _table_md(kind, key, results, thesis, lengths):
    lines = [f"### Table 3.{ {'max_error': 2, 'end_error': 3, 'mean_error': 4}[kind] } — "
             f"{kind.replace('_', ' ')} [m], thesis protocol (L = prediction length)", "",
             "| traj | axis | " + " | ".join(f"L={L}: thesis / literal / clean / **arx**"
                                             for L in lengths) + " |",
             "|---|---|" + "---|" * len(lengths)]
    worst_ratio = np.inf
    for name in ("mjt1", "mjt2", "mjt3", "mjt4"):
        for ax in "xyz":
            cells = []
            for L in lengths:
                th = thesis[kind][name][ax][str(L)]
                ours_l = results[(name, "arx-thesis-literal", L)]["stats"][ax][key]
                ours_t = results[(name, "arx-thesis", L)]["stats"][ax][key]
                ours = results[(name, "arx", L)]["stats"][ax][key]
                cells.append(f"{_fmt(th)} / {_fmt(ours_l)} / {_fmt(ours_t)} / "
                             f"**{_fmt(ours)}**")
                if th != 0:
                    worst_ratio = min(worst_ratio, abs(th) / max(abs(ours), 1e-300))
            lines.append(f"| {name} | {ax} | " + " | ".join(cells) + " |")
    return lines, worst_ratio


def _online_rows(traj_list, methods, horizons, dt, settings_for):
    """3-D RMSE [m] and µs/sample for each (method, H, trajectory)."""
    from ..intention import make_predictor, online_protocol

    rmse, cost = {}, {}
    for method in methods:
        for H in horizons:
            for tname, tr in traj_list:
                pred = make_predictor(method, H, dt=dt, **settings_for(method, H, tname))
                with np.errstate(all="ignore"):
                    res = online_protocol(pred, tr.position, tr.force)
                e = res["error"]
                rmse[(method, H, tname)] = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
                cost[(method, H, tname)] = res["us_per_sample"]
    return rmse, cost


def run(args) -> int:
    import matplotlib.pyplot as plt

    from ..intention import METHODS, THESIS_LENGTHS, error_stats, thesis_tables
    from ..intention.narx import load_narx, train_narx
    from ..plotting import AXIS_COLORS, save
    from ..trajectories import SensorNoise, read_trajectory, thesis_trajectory

    out = Path(args.out)
    make_folder(out)
    t_start = time.perf_counter()
    if args.hypotheses:
        text = "\n".join(["# Hypotheses for the thesis' ARX errors", "",
                          "Generated by `cocarry experiment thesis-prediction --hypotheses`.", ""]
                         + hypotheses_md(THESIS_LENGTHS))
        write_text(out / "hypotheses.md", text + "\n")
        print(text)
        print(f"thesis-prediction: wrote {out / 'hypotheses.md'}")
        return 0
    md = ["# Motion-intention prediction: thesis Tables 3.2–3.4 and the online protocol", "",
          "Generated by `cocarry experiment thesis-prediction"
          + (" --quick" if args.quick else "") + "`. Errors are truth − prediction [m].", ""]

    # ------------------------------------------------------------------ 1. thesis protocol
    thesis = thesis_tables()
    lengths = THESIS_LENGTHS
    res = thesis_tables_run(lengths)
    md += ["## 1. Thesis protocol (Algorithm 1), mjt1–4, force = 1 kg × a, 500 Hz", "",
           "Each cell: the thesis' value / `arx-thesis` under Algorithm 1's loop *as printed* "
           "(`thesis_protocol_literal`: start forces reused, one force per block dropped — this "
           "reproduces the thesis) / `arx-thesis` under Algorithm 1 as intended "
           "(`thesis_protocol`) / our improved `arx` (as intended). min_p = L start samples. "
           "`diverged`: the refitted na=5 model was unstable and the forecast overflowed or "
           "blew up (|error| > 1e3 · (ptp + 1 m)).", ""]
    ratios = []
    for kind, key in (("max_error", "max_abs_error"), ("end_error", "end_error"),
                      ("mean_error", "mean_error")):
        lines, r = _table_md(kind, key, res, thesis, lengths)
        md += lines + [""]
        ratios.append(r)
    zero_axes = max(abs(res[(n, "arx", L)]["stats"][ax][k])
                    for n in ("mjt1", "mjt2", "mjt3", "mjt4") for L in lengths for ax in "xyz"
                    for k in ("max_abs_error",)
                    if thesis["max_error"][n][ax][str(L)] == 0)
    n_div = sum(res[(n, "arx-thesis", L)]["diverged"] for n in ("mjt1", "mjt2", "mjt3", "mjt4")
                for L in lengths)
    md += [f"**Check:** smallest ratio thesis/|arx| over all non-zero thesis cells: "
           f"{min(ratios):.0f}× (goal ≥ 10×); largest |error| of `arx` on the axes that do not "
           f"move: {zero_axes:.1e} m (goal ≤ 1e-4). `arx-thesis` diverged in {n_div} of "
           f"{4 * len(lengths)} runs.", ""]
    ag = _agreement(res, thesis, "arx-thesis-literal", lengths)
    md += [f"**Reproduction:** `arx-thesis` under the loop as printed vs the thesis over "
           f"{ag['cells']} non-zero cells: median |log10(ours/thesis)| {ag['median_log10']:.2f}, "
           f"{100 * ag['within_2x']:.0f} % within 2×, {100 * ag['within_10x']:.0f} % within 10×, "
           f"sign agrees in {100 * ag['sign']:.0f} %, zero cells {_fmt(ag['zero_cells'])}, "
           f"diverged {ag['diverged']} of {4 * len(lengths)}.", ""]
    md += hypotheses_md(lengths)
    # arx-thesis: is the start length (min_p, not given in the thesis) the reason?
    from ..intention import batch_model, thesis_protocol

    md += ["`arx-thesis` sensitivity to `min_p` (not stated in the thesis): max error on the x "
           "axis [m].", "", "| traj | min_p | L=20 | L=50 | L=150 |", "|---|---|---|---|---|"]
    for name in ("mjt1", "mjt2"):
        trm = thesis_trajectory(name, mass=1.0)
        for mp in (12, 30, 100, 250, 500):
            cells = []
            for L in (20, 50, 150):
                with np.errstate(all="ignore"):
                    r = thesis_protocol(batch_model("arx-thesis"), trm.position, trm.force, L,
                                        min_p=mp)
                cells.append(_fmt(r["stats"]["x"]["max_abs_error"]))
            md.append(f"| {name} | {mp} | " + " | ".join(cells) + " |")
    md.append("")
    # why: conditioning of the na = 5 least-squares problem and the fitted poles
    from ..intention.arx import THESIS_ARX, _regressors, fit_arx

    tr4x = thesis_trajectory("mjt4", mass=1.0)
    md += ["Conditioning of the thesis' least-squares problem (mjt4, x axis, first n samples):",
           "", "| n | cond(regressors) | largest root modulus of fitted A(q) |", "|---|---|---|"]
    for n_fit in (50, 500, 3000):
        X, _ = _regressors(tr4x.position[:n_fit, 0], tr4x.force[:n_fit, 0], 5, 1, 1)
        mdl = fit_arx(tr4x.position[:n_fit, 0], tr4x.force[:n_fit, 0], THESIS_ARX)
        md.append(f"| {n_fit} | {np.linalg.cond(X):.1e} | "
                  f"{np.abs(np.roots(np.r_[1.0, mdl.a])).max():.7f} |")
    md.append("")
    # narx under the thesis protocol, summary
    narx_max = max(abs(res[(n, "narx", L)]["stats"][ax]["max_abs_error"])
                   for n in ("mjt1", "mjt2", "mjt3", "mjt4") for L in lengths for ax in "xyz")
    md += [f"The shipped `narx` network under the same protocol (force × 5, it was trained at "
           f"5 kg; no refit): largest |max error| over all cells {narx_max:.1e} m.", ""]
    us_thesis = {m: np.mean([res[(n, m, L)]["us_per_sample"] for n in ("mjt1", "mjt2", "mjt3",
                                                                          "mjt4")
                             for L in lengths]) for m in ("arx-thesis", "arx", "narx")}
    md += ["Thesis-protocol cost (refit + forecast, mean over all runs): "
           + ", ".join(f"`{m}` {v:.0f} µs/sample" for m, v in us_thesis.items()), ""]
    # figure like thesis Fig. 3.6: mjt4, L = 50
    tr4 = thesis_trajectory("mjt4", mass=1.0)
    fig, axs = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for i, ax in enumerate("xyz"):
        axs[i, 0].plot(tr4.t, tr4.position[:, i], "k", lw=1.2, label="ground truth")
        for m, ls in (("arx-thesis-literal", "-."), ("arx-thesis", ":"), ("arx", "--")):
            p = np.full_like(tr4.position, np.nan)
            pm = res[("mjt4", m, 50)]["prediction"]
            p[: len(pm)] = pm  # the printed loop's list may end before the data
            p[~(np.abs(p - tr4.position) < 1.0)] = np.nan  # diverged: not drawn
            axs[i, 0].plot(tr4.t, p[:, i], ls=ls, color=AXIS_COLORS[i], label=m)
            axs[i, 1].plot(tr4.t, tr4.position[:, i] - p[:, i], ls=ls, color=AXIS_COLORS[i],
                           label=m)
        axs[i, 0].set_ylabel(f"{ax} [m]")
        axs[i, 1].set_ylabel(f"error {ax} [m]")
        axs[i, 1].set_yscale("symlog", linthresh=1e-6)
        axs[i, 1].set_ylim(-1.0, 1.0)
        lo, hi = tr4.position[:, i].min(), tr4.position[:, i].max()
        axs[i, 0].set_ylim(lo - 0.1, hi + 0.1)
    axs[0, 0].legend(fontsize=8)
    axs[0, 1].legend(fontsize=8)
    axs[-1, 0].set_xlabel("time [s]")
    axs[-1, 1].set_xlabel("time [s]")
    fig.suptitle("Thesis protocol, mjt4, L = 50 (cf. thesis Fig. 3.6); -literal: loop as "
                 "printed; gaps: diverged (|error| > 1 m)")
    fig.tight_layout()
    save(fig, out / "thesis_protocol_mjt4_L50.png")
    md += ["![thesis protocol mjt4](thesis_protocol_mjt4_L50.png)", ""]

    # ------------------------------------------------------------------ 2. NARX closed loop
    net = load_narx()
    md += ["## 2. NARX network closed loop on mjt1–4 (5 kg, as thesis §3.2)", "",
           f"Shipped model: {net.n_params} parameters, trained by `{net.meta.get('command')}` "
           f"({net.meta.get('trajectories')} random trajectories × 3 axes, excerpts of "
           f"{net.meta.get('window')} samples, noise augmentation "
           f"{net.meta.get('noise')}, stop: {net.meta.get('stop')} after "
           f"{net.meta.get('epochs_run')} LM epochs).", "",
           "| traj | RMSE x [mm] | RMSE y [mm] | RMSE z [mm] |", "|---|---|---|---|"]
    for name in ("mjt1", "mjt2", "mjt3", "mjt4"):
        tr = thesis_trajectory(name, mass=5.0)
        st = error_stats(tr.position - net.simulate(tr.force, tr.position[0]))
        md.append(f"| {name} | " + " | ".join(f"{1e3 * st[a]['rmse']:.4f}" for a in "xyz") + " |")
    md.append("")

    # ------------------------------------------------------------------ 3a. online, mjt
    names = ("mjt1", "mjt2") if args.quick else ("mjt1", "mjt2", "mjt3", "mjt4")
    trajs = []
    for k, name in enumerate(names):
        tr = thesis_trajectory(name, mass=5.0)
        noisy = SensorNoise(seed=100 + k).apply(tr.force)
        trajs.append((name, tr.copy(force=noisy)))
    rmse, cost = _online_rows(trajs, METHODS, HORIZONS, 0.002, lambda m, H, t: {})
    md += ["## 3. Online H-step-ahead protocol", "",
           "### 3a. mjt trajectories, 500 Hz, force = 5 kg × a + UR10e sensor noise (seeded)", "",
           "3-D RMSE of x(t+H) − x̂(t+H|t) [mm], default settings (nothing tuned).", "",
           "| method | " + " | ".join(f"{n} H={H}" for H in HORIZONS for n in names) + " |",
           "|---|" + "---|" * (len(HORIZONS) * len(names))]
    for m in METHODS:
        md.append(f"| {m} | " + " | ".join(f"{1e3 * rmse[(m, H, n)]:.3f}" for H in HORIZONS
                                           for n in names) + " |")
    md += ["", "Cost per sample at 500 Hz [µs] (mean over trajectories; `step` incl. checks):",
           "", "| method | " + " | ".join(f"H={H}" for H in HORIZONS) + " |",
           "|---|" + "---|" * len(HORIZONS)]
    for m in METHODS:
        md.append(f"| {m} | " + " | ".join(f"{np.mean([cost[(m, H, n)] for n in names]):.0f}"
                                           for H in HORIZONS) + " |")
    md.append("")

    # ------------------------------------------------------------------ 3b. real recordings
    data = Path(args.data) if args.data else Path(__file__).resolve().parents[3].parent / \
        "shared" / "data" / "thesis"
    files = [data / f"physical_traj_{k}.csv" for k in (1, 2)]
    if all(f.exists() for f in files):
        rec = [(f"rec{k}", read_trajectory(f, "thesis", args.rate)) for k, f in
               zip((1, 2), files, strict=True)]
        dt = 1.0 / args.rate
        # narx per recording: trained on that recording (3 axes as blocks), used on the other
        nets = {}
        for name, tr in rec:
            blocks = [(tr.position[:, i], tr.force[:, i]) for i in range(3)]
            blocks += [(tr.position[: len(tr.position) // 2, i],
                        tr.force[: len(tr.position) // 2, i]) for i in range(3)]
            nets[name] = train_narx(blocks, epochs=60, seed=0, progress=False, dt=dt,
                                    val_fraction=0.3)
        from ..intention import fit_direct

        direct_models = {name: fit_direct([(tr.position, tr.force)], dt, horizons=HORIZONS)
                         for name, tr in rec}
        loo = {}
        chosen = {}
        for (train_name, train_tr), (test_name, test_tr) in ((rec[0], rec[1]), (rec[1], rec[0])):
            for m in METHODS:
                for H in HORIZONS:
                    best, best_s = np.inf, None
                    for s in GRIDS[m]:
                        s = dict(s)
                        if m == "narx":
                            s["model"] = nets[train_name]
                        if m in ("direct", "mix"):
                            s["model"] = direct_models[train_name]
                        r, _ = _online_rows([(train_name, train_tr)], [m], [H], dt,
                                            lambda *_a, s=s: s)
                        if r[(m, H, train_name)] < best:
                            best, best_s = r[(m, H, train_name)], s
                    r, c = _online_rows([(test_name, test_tr)], [m], [H], dt,
                                        lambda *_a, s=best_s: s)
                    loo[(m, H, test_name)] = r[(m, H, test_name)]
                    chosen[(m, H, test_name)] = {k: v for k, v in best_s.items() if k != "model"}
        md += [f"### 3b. Real recordings (base-frame force, {args.rate:g} Hz assumed), "
               "leave-one-out", "",
               "3-D RMSE [mm] on the test recording; settings chosen on the other one. "
               "Horizons in samples.", "",
               "| method | " + " | ".join(f"test {n} H={H}" for H in HORIZONS for n in
                                          ("rec1", "rec2")) + " | mean vs cv, H=10/20/50 |",
               "|---|" + "---|" * (2 * len(HORIZONS) + 1)]
        for m in METHODS:
            rel = []
            for H in HORIZONS:
                a = np.mean([loo[(m, H, n)] for n in ("rec1", "rec2")])
                b = np.mean([loo[("cv", H, n)] for n in ("rec1", "rec2")])
                rel.append(f"{100 * (a / b - 1):+.0f} %")
            md.append(f"| {m} | " + " | ".join(f"{1e3 * loo[(m, H, n)]:.2f}" for H in HORIZONS
                                               for n in ("rec1", "rec2"))
                      + " | " + " / ".join(rel) + " |")
        md += ["", "How far does the force lead the motion? Correlation of the increment "
               "x(t) − x(t−1) with the base-frame force f(t − ℓ), mean of the x and y axes:", "",
               "| recording | " + " | ".join(f"ℓ={lag}" for lag in (0, 5, 10, 15, 20, 30))
               + " |", "|---|" + "---|" * 6]
        for name, tr in rec:
            v = np.diff(tr.position, axis=0)
            f = tr.force[1:]
            cells = []
            for lag in (0, 5, 10, 15, 20, 30):
                c = np.mean([np.corrcoef(v[lag:, i], f[: len(f) - lag, i])[0, 1]
                             for i in range(2)])
                cells.append(f"{c:.3f}")
            md.append(f"| {name} | " + " | ".join(cells) + " |")
        md += ["", "Settings chosen on the training recording:", ""]
        for m in METHODS:
            if len(GRIDS[m]) > 1:
                md.append(f"- `{m}`: " + "; ".join(
                    f"H={H} test {n}: {chosen[(m, H, n)]}" for H in HORIZONS
                    for n in ("rec1", "rec2")))
        md.append("")
        # figure: H = 50 on rec1 (tuned on rec2): best non-baseline vs cv and hold
        best_m = min((m for m in METHODS if m not in ("hold", "cv")),
                     key=lambda m: np.mean([loo[(m, 50, n)] for n in ("rec1", "rec2")]))
        from ..intention import make_predictor, online_protocol

        tr = rec[0][1]
        fig, axs = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
        for m, ls in (("cv", ":"), (best_m, "--")):
            s = dict(chosen[(m, 50, "rec1")])
            if m == "narx":
                s["model"] = nets["rec2"]
            if m in ("direct", "mix"):
                s["model"] = direct_models["rec2"]
            r = online_protocol(make_predictor(m, 50, dt=dt, **s), tr.position, tr.force)
            for i in range(3):
                axs[i].plot(tr.t[50:], r["prediction"][:-50, i], ls=ls, label=m,
                            color=AXIS_COLORS[i] if m != "cv" else "0.5")
        for i, ax in enumerate("xyz"):
            axs[i].plot(tr.t, tr.position[:, i], "k", lw=1.2, label="ground truth")
            axs[i].set_ylabel(f"{ax} [m]")
            axs[i].grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        axs[-1].set_xlabel(f"time [s] at the assumed {args.rate:g} Hz")
        fig.suptitle("Online protocol, H = 50 samples, physical_traj_1 (settings from traj 2)")
        fig.tight_layout()
        save(fig, out / "online_rec1_H50.png")
        md += ["![online rec1](online_rec1_H50.png)", ""]
    else:
        md += ["### 3b. Real recordings: skipped (data folder not found: "
               f"{data})", ""]
    md += [f"Total run time {time.perf_counter() - t_start:.0f} s."]
    write_text(out / "report.md", "\n".join(md) + "\n")
    print(f"thesis-prediction: wrote {out / 'report.md'}")
    return 0
