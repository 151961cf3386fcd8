"""Tuning against a population: Optuna (TPE, seeded) over scenario keys, each trial a study.

The study file's ``[tune]`` table says what to tune and against what::

    [tune]
    metric = "rms_interaction_force"   # a metric of metrics.json
    statistic = "median"               # median | mean | p5 | p95 | max, over runs that did not fail
    n = 20                             # samples per trial (default: the study's n)
    trials = 20
    [tune.params]                      # dotted keys -> range (uniform / loguniform / choice)
    "admittance.mass" = { loguniform = [0.5, 6.0] }
    "admittance.damping" = { uniform = [2.0, 60.0] }
    [tune.constraints]                 # upper bounds: failure_rate, or STATISTIC.metric
    failure_rate = 0.0
    "p95.peak_interaction_force" = 40.0

Every trial runs the same samples (the study's seed: common random numbers) with the trial's
values set (a per-axis key gets one value for all axes), through :func:`run_study`. The
objective is ``statistic(metric)``; the constraints go to Optuna's constrained TPE
(``Trial.set_constraint`` with the largest ``value − bound``: a trial is feasible when every
``value − bound ≤ 0``; a failure rate of
0 also means the speed limit was respected, since a run above it is not stable). The defaults
(the base scenario with ``[set]``) are evaluated on the same samples, so "better than the
defaults" is measured on the same population. Outputs in ``DIR``: ``optuna.db`` (SQLite; a
second call resumes the study, ``optuna-dashboard sqlite:///DIR/optuna.db`` opens it),
``tune.json`` (defaults, every trial, the best), ``best.toml`` (the best settings as a
scenario) and each trial's ``results.csv`` under ``trials/``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CocarryError
from .overrides import apply_overrides, scenario_toml
from .study import (
    METRIC_COLUMNS,
    TIMING_COLUMNS,
    Distribution,
    StudySpec,
    parse_distribution,
    run_study,
)

__all__ = ["STATISTICS", "TuneSpec", "parse_tune", "population_value", "tune"]

STATISTICS = ("median", "mean", "p5", "p95", "max")
_TUNABLE_METRICS = tuple(m for m in METRIC_COLUMNS if m not in TIMING_COLUMNS)


@dataclass(frozen=True)
class TuneSpec:
    """A validated ``[tune]`` table."""

    metric: str
    statistic: str
    n: int
    trials: int
    params: dict[str, Distribution]
    constraints: dict[str, float]


def _stat_metric(text: str, where: str) -> tuple[str, str]:
    stat, _, metric = text.partition(".")
    if stat not in STATISTICS or metric not in _TUNABLE_METRICS:
        raise CocarryError(f"{where}: unknown constraint {text!r} (failure_rate, or "
                           f"STATISTIC.metric with STATISTIC in {', '.join(STATISTICS)} and a "
                           f"metric of {', '.join(_TUNABLE_METRICS)})")
    return stat, metric


def parse_tune(spec: StudySpec, params: list[str] | None = None,
               trials: int | None = None) -> TuneSpec:
    """The study's ``[tune]`` table, with ``params`` choosing some of ``[tune.params]`` and
    ``trials`` overriding its number of trials."""
    src = f"{spec.source}: [tune]"
    raw = spec.tune
    allowed = ("metric", "statistic", "n", "trials", "params", "constraints")
    for k in raw:
        if k not in allowed:
            raise CocarryError(f"{src}: unknown key {k!r} (allowed: {', '.join(allowed)})")
    metric = raw.get("metric", "rms_interaction_force")
    if metric not in _TUNABLE_METRICS:
        raise CocarryError(f"{src}: metric: unknown metric {metric!r} "
                           f"(choose from {', '.join(_TUNABLE_METRICS)})")
    stat = raw.get("statistic", "median")
    if stat not in STATISTICS:
        raise CocarryError(f"{src}: statistic: expected one of {', '.join(STATISTICS)}, "
                           f"got {stat!r}")
    n = raw.get("n", spec.n)
    t = trials if trials is not None else raw.get("trials", 20)
    for name, v in (("n", n), ("trials", t)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise CocarryError(f"{src}: {name}: expected a positive integer, got {v!r}")
    praw = raw.get("params", {})
    if not isinstance(praw, dict) or not praw:
        raise CocarryError(f"{src}: [tune.params] must name at least one key with its range")
    all_params = {}
    for key, val in praw.items():
        d = parse_distribution(val, f"{src}.params {key!r}")
        if d.kind == "normal":
            raise CocarryError(f"{src}.params {key!r}: a tuned range is uniform, loguniform "
                               "or choice")
        if key in spec.vary:
            raise CocarryError(f"{src}.params {key!r}: is also in [vary]")
        all_params[key] = d
    if params:
        unknown = [p for p in params if p not in all_params]
        if unknown:
            raise CocarryError(f"--params: {unknown[0]!r} has no range in [tune.params] "
                               f"(has: {', '.join(all_params)})")
        all_params = {p: all_params[p] for p in params}
    for key, d in all_params.items():       # the bounds must make valid scenarios
        for v in d.extremes():
            apply_overrides(spec.base_scenario(), {key: v}, check_components=False,
                            source=f"{src}.params {key!r} = {v!r}")
    craw = raw.get("constraints", {})
    if not isinstance(craw, dict):
        raise CocarryError(f"{src}: [tune.constraints] must be a table")
    cons = {}
    for k, v in craw.items():
        if k != "failure_rate":
            _stat_metric(k, f"{src}.constraints")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise CocarryError(f"{src}.constraints {k!r}: expected a finite number, got {v!r}")
        cons[k] = float(v)
    return TuneSpec(metric=metric, statistic=stat, n=n, trials=t, params=all_params,
                    constraints=cons)


def population_value(rows: list[dict], stat: str, metric: str) -> float:
    """``stat`` of ``metric`` over the rows that did not fail (``inf`` if all failed)."""
    x = np.array([r[metric] for r in rows if not r["failed"] and r[metric] is not None], float)
    if x.size == 0:
        return math.inf
    return float({"median": np.median, "mean": np.mean, "max": np.max,
                  "p5": lambda a: np.quantile(a, 0.05),
                  "p95": lambda a: np.quantile(a, 0.95)}[stat](x))


def _evaluate(spec: StudySpec, ts: TuneSpec, values: dict, out: Path, workers, ray,
              ray_address) -> dict:
    trial_spec = spec.with_changes(n=ts.n, fixed=values)
    res = run_study(trial_spec, out, workers=workers, ray=ray, ray_address=ray_address,
                    resume=True, progress=False, report=False)
    rows = res.rows
    fail = sum(bool(r["failed"]) for r in rows) / len(rows)
    value = population_value(rows, ts.statistic, ts.metric)
    cons = {}
    for k, bound in ts.constraints.items():
        got = fail if k == "failure_rate" else population_value(rows, *_stat_metric(k, ""))
        cons[k] = {"value": got, "bound": bound, "excess": got - bound}
    return {"values": values, "objective": value, "failure_rate": fail, "constraints": cons,
            "feasible": all(c["excess"] <= 0 for c in cons.values()) and math.isfinite(value)}


def tune(spec: StudySpec, out: str | Path, *, params: list[str] | None = None,
         trials: int | None = None, seed: int | None = None, workers: int | None = None,
         ray: bool = False, ray_address: str | None = None, progress: bool = True,
         log: Callable[[str], None] | None = None) -> dict:
    """Tune ``[tune.params]`` (or the ``params`` chosen) with Optuna's seeded TPE; returns
    what ``tune.json`` holds (see the module docstring)."""
    try:
        import optuna
    except ImportError:
        raise CocarryError("cocarry tune needs Optuna: pip install -e '.[tune]'") from None
    ts = parse_tune(spec, params, trials)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seed = spec.seed if seed is None else seed
    default = _evaluate(spec, ts, {}, out / "trials" / "defaults", workers, ray, ray_address)
    if log:
        log(f"defaults: {ts.statistic} {ts.metric} = {default['objective']:.4g}, failure rate "
            f"{100 * default['failure_rate']:.1f} %")

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed)     # constrained by Trial.set_constraint
    storage = f"sqlite:///{(out / 'optuna.db').resolve()}"
    study = optuna.create_study(study_name=spec.name, storage=storage, sampler=sampler,
                                direction="minimize", load_if_exists=True)

    def objective(trial):
        values = {}
        for key, d in ts.params.items():
            if d.kind == "uniform":
                values[key] = trial.suggest_float(key, *d.params)
            elif d.kind == "loguniform":
                values[key] = trial.suggest_float(key, *d.params, log=True)
            else:
                values[key] = trial.suggest_categorical(key, list(d.params))
        ev = _evaluate(spec, ts, values, out / "trials" / f"trial_{trial.number:04d}", workers,
                       ray, ray_address)
        excess = [c["excess"] for c in ev["constraints"].values()]
        excess.append(0.0 if math.isfinite(ev["objective"]) else 1.0)
        # one constraint value (the largest excess) and one attribute: every storage write is
        # an SQLite commit (~10 ms on a busy disk)
        trial.set_constraint("violation", float(max(excess)))
        trial.set_user_attr("evaluation", json.loads(json.dumps(ev, default=float)))
        return ev["objective"] if math.isfinite(ev["objective"]) else 1e9

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    todo = max(0, ts.trials - len(done))
    study.optimize(objective, n_trials=todo, show_progress_bar=progress and todo > 0)
    completed = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    feasible = [t for t in completed if t.user_attrs["evaluation"]["feasible"]]
    best_t = min(feasible or completed, key=lambda t: (t.value, t.number))
    best = best_t.user_attrs["evaluation"]
    report = {
        "study": spec.name, "source": spec.source, "seed": seed, "samples_per_trial": ts.n,
        "objective": f"{ts.statistic} {ts.metric}", "constraints": ts.constraints,
        "params": {k: {"kind": d.kind, "range": list(d.params)} for k, d in ts.params.items()},
        "defaults": default, "best_trial": best_t.number, "best": best,
        "best_feasible": bool(feasible),
        "improvement": (1.0 - best["objective"] / default["objective"]
                        if default["objective"] and math.isfinite(default["objective"])
                        else None),
        "trials": [{"number": t.number, "objective": t.value, **t.user_attrs["evaluation"]}
                   for t in completed],
        "storage": storage,
    }
    from ..cli._common import write_json

    write_json(out / "tune.json", report)
    best_scen = apply_overrides(spec.base_scenario(), best["values"],
                                source=f"{spec.source}: best trial")
    best_scen = apply_overrides(best_scen, {"name": f"{spec.name}-tuned"})
    (out / "best.toml").write_text(scenario_toml(
        best_scen, header=(f"tuned by cocarry tune on {spec.source} (trial {best_t.number}, "
                           f"seed {seed}): {ts.statistic} {ts.metric} = "
                           f"{best['objective']:.6g} vs {default['objective']:.6g} with the "
                           f"defaults, over {ts.n} samples x {len(spec.levels)} levels")))
    if log:
        log(f"best (trial {best_t.number}{'' if feasible else ', NO feasible trial'}): "
            + ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                        for k, v in best["values"].items())
            + f": {ts.statistic} {ts.metric} = {best['objective']:.4g} (defaults "
              f"{default['objective']:.4g}); {out / 'best.toml'}")
    return report
