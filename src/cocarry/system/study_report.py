"""A study's ``summary.json`` and figures, from its table (:mod:`cocarry.system.study`).

``summary.json`` has, for the whole study (``"all"``) and for every level of every factor
(``"controller=demo"``): the number of runs, the failure rate and its reasons (numbers in a
reason are replaced by ``#`` so that "IK missed the compliant pose in 12 cycles" and "... 40
cycles" count together), and for each metric over the runs that did not fail its median, 5 and
95 % quantiles (numpy's linear interpolation) with percentile-bootstrap 95 % confidence
intervals (:func:`scipy.stats.bootstrap`, 1000 resamples, seeded with the study's seed), and
its mean; booleans give the fraction that is true. With factors, ``"paired"`` compares every
level with its factor's first level on the same samples: the relative change ``b / a − 1`` of
the force and tracking metrics (median, 5–95 %, bootstrap CI of the median), over the samples
where neither run failed. ``"by_parameter"``: for each varied number (and the random path's
length and speed), its terciles over the samples (each value of a ``choice``) and, per level
of the first factor, the failure rate and the RMS force's median and 95th percentile in each.

``summary.md`` shows the main numbers as Markdown tables (:func:`summary_markdown`).
Figures: ``distributions.png`` (histograms of the main metrics per level),
``metric_vs_parameters.png`` (the human's RMS force against each varied number),
``failure_map.png`` (failed runs over the first two varied numbers, by reason).
"""

from __future__ import annotations

import re
import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["FIGURES", "NUMERIC_METRICS", "PAIRED_METRICS", "bootstrap_ci", "summarise",
           "summary_markdown", "write_report"]

NUMERIC_METRICS = ("rms_interaction_force", "peak_interaction_force", "rms_tracking_error",
                   "peak_tracking_error", "max_tcp_speed", "min_energy_tank",
                   "rms_compliant_vs_tcp", "speed_limited_fraction", "ik_failures",
                   "torque_saturated_steps")
BOOL_METRICS = ("stable", "settled_at_end", "tcp_speed_within_limit")
PAIRED_METRICS = ("rms_interaction_force", "peak_interaction_force", "rms_tracking_error")
RESAMPLES = 1000
CONFIDENCE = 0.95
FIGURES = {
    "distributions.png": "distributions of the main metrics, per factor level",
    "metric_vs_parameters.png": "human's RMS force on the object against each varied number",
    "failure_map.png": "where runs failed, over the first two varied numbers, by reason",
}


def bootstrap_ci(x: np.ndarray, q: float, seed: int) -> list[float] | None:
    """Percentile-bootstrap :data:`CONFIDENCE` interval of the ``q`` quantile of ``x``
    (``q = 0.5``: the median), :data:`RESAMPLES` resamples; ``None`` for fewer than 2 values."""
    from scipy.stats import bootstrap

    x = np.asarray(x, float)
    if x.size < 2:
        return None
    if np.ptp(x) == 0:
        return [float(x[0]), float(x[0])]

    def stat(a, axis=-1):
        return np.quantile(a, q, axis=axis)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # a degenerate resample distribution warns
        r = bootstrap((x,), stat, n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                      method="percentile", vectorized=True, rng=np.random.default_rng(seed))
    return [float(r.confidence_interval.low), float(r.confidence_interval.high)]


def _stats(x: np.ndarray, seed: int) -> dict:
    x = np.asarray(x, float)
    if x.size == 0:
        return {"n": 0}
    out = {"n": int(x.size), "median": float(np.median(x)), "p5": float(np.quantile(x, 0.05)),
           "p95": float(np.quantile(x, 0.95)), "mean": float(np.mean(x))}
    for name, q in (("median", 0.5), ("p5", 0.05), ("p95", 0.95)):
        out[f"{name}_ci"] = bootstrap_ci(x, q, seed)
    return out


def _reason_key(reason: str) -> str:
    return re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "#", reason or "")


def _group(rows: list[dict], seed: int) -> dict:
    ok = [r for r in rows if not r["failed"]]
    failed = [r for r in rows if r["failed"]]
    out = {"runs": len(rows), "failed": len(failed),
           "failure_rate": len(failed) / len(rows) if rows else 0.0,
           "failure_reasons": dict(Counter(_reason_key(r["reason"]) for r in failed)
                                   .most_common()),
           "metrics": {}}
    for k in NUMERIC_METRICS:
        vals = np.array([r[k] for r in ok if r.get(k) is not None], float)
        out["metrics"][k] = _stats(vals, seed)
    for k in BOOL_METRICS:
        vals = [bool(r[k]) for r in rows if r.get(k) is not None]
        out["metrics"][k] = {"n": len(vals),
                             "fraction_true": float(np.mean(vals)) if vals else None}
    return out


def summarise(spec, rows: list[dict]) -> dict:
    """The ``summary.json`` of a finished study (see the module docstring)."""
    groups = {"all": _group(rows, spec.seed)}
    for f in spec.factors:
        for label, _ in f.levels:
            groups[f"{f.name}={label}"] = _group([r for r in rows if str(r[f.name]) == label],
                                                 spec.seed)
    out = {"study": spec.name, "description": spec.description, "source": spec.source,
           "n": spec.n, "runs": len(rows), "seed": spec.seed, "digest": spec.digest(),
           "confidence": CONFIDENCE, "bootstrap_resamples": RESAMPLES,
           "statistics_over": "runs that did not fail", "groups": groups}
    paired = {}
    names = [f.name for f in spec.factors]
    for f in spec.factors:
        ref = f.levels[0][0]
        others = [n for n in names if n != f.name]

        def key(r, others=others):
            return (r["sample"], *(str(r[o]) for o in others))

        by_ref = {key(r): r for r in rows if str(r[f.name]) == ref}
        for label, _ in f.levels[1:]:
            pairs = [(by_ref.get(key(r)), r) for r in rows if str(r[f.name]) == label]
            pairs = [(a, b) for a, b in pairs if a is not None]
            both = [(a, b) for a, b in pairs if not a["failed"] and not b["failed"]]
            entry = {"pairs": len(pairs), "both_ok": len(both),
                     "failed_only_reference": sum(a["failed"] and not b["failed"]
                                                  for a, b in pairs),
                     "failed_only_this": sum(b["failed"] and not a["failed"] for a, b in pairs),
                     "relative_change": {}}
            for m in PAIRED_METRICS:
                ch = np.array([b[m] / a[m] - 1.0 for a, b in both if a[m]], float)
                entry["relative_change"][m] = _stats(ch, spec.seed)
            paired[f"{f.name}: {label} vs {ref}"] = entry
    if paired:
        out["paired"] = paired
    out["by_parameter"] = _by_parameter(spec, rows)
    return out


def _by_parameter(spec, rows: list[dict], bins: int = 3) -> dict:
    """Per varied number: its range cut at its terciles (over all samples); per cut and factor
    level: runs, failure rate, median and 95th percentile of the human's RMS force."""
    out = {}
    for key in _numeric_params(spec, rows):
        x = np.array([r[key] for r in rows], float)
        d = spec.vary.get(key)
        if d is not None and d.kind == "choice":        # one cell per value
            vals = sorted(set(x.tolist()))
            cuts = [(v, v) for v in vals]
            edges = np.array(vals)
        else:
            edges = np.quantile(x, np.linspace(0.0, 1.0, bins + 1))
            cuts = list(zip(edges[:-1], edges[1:], strict=True))
        per = {}
        for name, rs in _levels(spec, rows):
            cells = []
            for i, (lo, hi) in enumerate(cuts):
                sub = [r for r in rs if lo <= r[key] <= hi
                       and (i == len(cuts) - 1 or lo == hi or r[key] < hi)]
                ok = np.array([r["rms_interaction_force"] for r in sub if not r["failed"]],
                              float)
                cells.append({"range": [float(lo), float(hi)], "runs": len(sub),
                              "failure_rate": (sum(bool(r["failed"]) for r in sub) / len(sub)
                                               if sub else None),
                              "rms_force_median": float(np.median(ok)) if ok.size else None,
                              "rms_force_p95": float(np.quantile(ok, 0.95)) if ok.size
                              else None})
            per[name] = cells
        out[key] = {"edges": [float(e) for e in edges], "levels": per}
    return out


# --------------------------------------------------------------------------- figures
def _numeric_params(spec, rows) -> list[str]:
    keys = [k for k in spec.vary if all(isinstance(r.get(k), int | float)
                                        and not isinstance(r.get(k), bool) for r in rows)]
    if spec.random_path is not None:
        keys += ["path.length", "path.speed"]
    return keys


def _levels(spec, rows):
    """``(label, rows)`` per level of the first factor (the whole study without factors)."""
    if not spec.factors:
        return [("all runs", rows)]
    f = spec.factors[0]
    return [(f"{f.name}={label}", [r for r in rows if str(r[f.name]) == label])
            for label, _ in f.levels]


def plot_study(spec, rows: list[dict], out: Path) -> list[Path]:
    """The figures of :data:`FIGURES`; returns their paths."""
    from ..plotting import plt, save

    out = Path(out)
    paths = []
    levels = _levels(spec, rows)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    # distributions
    panels = [("rms_interaction_force", "human's RMS force on the object [N]"),
              ("peak_interaction_force", "peak force [N]"),
              ("rms_tracking_error", "RMS tracking error [m]"),
              ("max_tcp_speed", "max TCP speed [m/s]")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, (k, label) in zip(axes.ravel(), panels, strict=True):
        allv = np.array([r[k] for r in rows if not r["failed"] and r[k] is not None], float)
        if allv.size == 0:
            ax.set_title(f"{label}: no successful run")
            continue
        bins = np.linspace(allv.min(), allv.max(), 31) if np.ptp(allv) > 0 else 10
        for i, (name, rs) in enumerate(levels):
            v = np.array([r[k] for r in rs if not r["failed"] and r[k] is not None], float)
            if v.size:
                ax.hist(v, bins=bins, alpha=0.5, color=colors[i % len(colors)],
                        label=f"{name} (median {np.median(v):.3g})")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{spec.name}: metric distributions over the runs that did not fail")
    fig.tight_layout()
    paths.append(save(fig, out / "distributions.png"))
    # metric vs parameters
    params = _numeric_params(spec, rows)[:6]
    if params:
        ncol = min(3, len(params))
        nrow = int(np.ceil(len(params) / ncol))
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False)
        for ax, p in zip(axes.ravel(), params, strict=False):
            for i, (name, rs) in enumerate(levels):
                ok = [r for r in rs if not r["failed"]]
                ax.scatter([r[p] for r in ok], [r["rms_interaction_force"] for r in ok], s=6,
                           alpha=0.5, color=colors[i % len(colors)], label=name)
            d = spec.vary.get(p)
            if d is not None and d.kind == "loguniform":
                ax.set_xscale("log")
            ax.set_xlabel(p)
            ax.set_ylabel("RMS force [N]")
            ax.grid(alpha=0.3)
        for ax in axes.ravel()[len(params):]:
            ax.set_visible(False)
        axes.ravel()[0].legend(fontsize=7)
        fig.suptitle(f"{spec.name}: the human's RMS force against the varied parameters")
        fig.tight_layout()
        paths.append(save(fig, out / "metric_vs_parameters.png"))
    # failure map
    all_params = _numeric_params(spec, rows)
    px = all_params[0] if all_params else "run"
    py = all_params[1] if len(all_params) > 1 else "rms_interaction_force"
    fig, axes = plt.subplots(1, len(levels), figsize=(5 * len(levels), 4.2), squeeze=False)
    reasons = sorted({_reason_key(r["reason"]) for r in rows if r["failed"]})
    for ax, (name, rs) in zip(axes.ravel(), levels, strict=True):
        ok = [r for r in rs if not r["failed"]]
        ax.scatter([r[px] for r in ok], [r[py] if r[py] is not None else np.nan for r in ok],
                   s=5, color="0.7", label=f"ok ({len(ok)})")
        for i, reason in enumerate(reasons):
            fr = [r for r in rs if r["failed"] and _reason_key(r["reason"]) == reason]
            if fr:
                y = [r[py] if r.get(py) is not None else np.nan for r in fr]
                ax.scatter([r[px] for r in fr], y, s=18, marker="x",
                           color=colors[i % len(colors)], label=f"{reason[:50]} ({len(fr)})")
        d = spec.vary.get(px)
        if d is not None and d.kind == "loguniform":
            ax.set_xscale("log")
        d = spec.vary.get(py)
        if d is not None and d.kind == "loguniform":
            ax.set_yscale("log")
        ax.set_xlabel(px)
        ax.set_ylabel(py)
        ax.set_title(f"{name}: {len(rs) - len(ok)} of {len(rs)} failed", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(f"{spec.name}: failure map")
    fig.tight_layout()
    paths.append(save(fig, out / "failure_map.png"))
    return paths


_MD_METRICS = (("rms_interaction_force", "RMS force [N]", 1.0, "{:.2f}"),
               ("peak_interaction_force", "peak force [N]", 1.0, "{:.1f}"),
               ("rms_tracking_error", "RMS tracking error [mm]", 1e3, "{:.1f}"),
               ("max_tcp_speed", "max TCP speed [m/s]", 1.0, "{:.3f}"))


def summary_markdown(summary: dict) -> str:
    """``summary.md``: the summary's groups and paired comparisons as Markdown tables (median
    [95 % CI] and 5–95 % of the main metrics, failure rate and the commonest reasons)."""
    def cell(m, scale, fmt):
        if not m.get("n"):
            return "—"
        ci = m.get("median_ci")
        c = f" [{fmt.format(scale * ci[0])}, {fmt.format(scale * ci[1])}]" if ci else ""
        return (f"{fmt.format(scale * m['median'])}{c}<br>5–95 %: {fmt.format(scale * m['p5'])}"
                f"–{fmt.format(scale * m['p95'])}")

    lines = [f"Study `{summary['study']}`: {summary['runs']} runs ({summary['n']} samples), "
             f"seed {summary['seed']}; median [95 % bootstrap CI] and 5–95 % over the runs that "
             "did not fail.", "",
             "| group | runs | failed | " + " | ".join(h for _, h, _, _ in _MD_METRICS)
             + " | failure reasons |",
             "|---|---|---|" + "---|" * len(_MD_METRICS) + "---|"]
    for name, g in summary["groups"].items():
        reasons = "; ".join(f"{k[:70]} ({v})" for k, v in list(g["failure_reasons"].items())[:3])
        lines.append(f"| {name} | {g['runs']} | {100 * g['failure_rate']:.1f} % | "
                     + " | ".join(cell(g["metrics"][k], sc, f) for k, _, sc, f in _MD_METRICS)
                     + f" | {reasons or '—'} |")
    if summary.get("paired"):
        lines += ["", "Paired, on the same samples (relative change b / a − 1 where neither run "
                  "failed; median [95 % CI], 5–95 %):", "",
                  "| comparison | pairs (both ok) | failed only a / only b | RMS force | peak "
                  "force | RMS tracking error |", "|---|---|---|---|---|---|"]
        for name, p in summary["paired"].items():
            ch = p["relative_change"]
            cells = [cell(ch[k], 100.0, "{:+.0f} %") for k in PAIRED_METRICS]
            lines.append(f"| {name} | {p['pairs']} ({p['both_ok']}) | "
                         f"{p['failed_only_reference']} / {p['failed_only_this']} | "
                         + " | ".join(cells) + " |")
    for key, b in summary.get("by_parameter", {}).items():
        levels = list(b["levels"])
        cuts = [c["range"] for c in b["levels"][levels[0]]]
        lines += ["", f"By `{key}` (terciles of the samples, or its values): failure rate; "
                  "median / 95th "
                  "percentile of the RMS force [N] over the runs that did not fail:", "",
                  "| level | " + " | ".join(f"{lo:.4g}" if lo == hi else f"{lo:.4g} – {hi:.4g}"
                                          for lo, hi in cuts) + " |",
                  "|---|" + "---|" * len(cuts)]
        for lv in levels:
            cells = []
            for c in b["levels"][lv]:
                if not c["runs"]:
                    cells.append("—")
                    continue
                med = "—" if c["rms_force_median"] is None else (
                    f"{c['rms_force_median']:.2f} / {c['rms_force_p95']:.2f}")
                cells.append(f"{100 * c['failure_rate']:.0f} %; {med}")
            lines.append(f"| {lv} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(spec, rows: list[dict], out: Path, *, figures: bool = True,
                 log: Callable[[str], None] | None = None) -> dict:
    """Write ``summary.json``, ``summary.md`` (and the figures) of a finished study; returns the
    summary."""
    from ..cli._common import write_json

    summary = summarise(spec, rows)
    write_json(Path(out) / "summary.json", summary)
    (Path(out) / "summary.md").write_text(summary_markdown(summary))
    if figures:
        for p in plot_study(spec, rows, out):
            if log:
                log(f"  figure {p}")
    return summary
