"""``cocarry experiment assistance``: how much does intention + impedance adaptation help?

The comparison the thesis could not make (it never closed the loop with a human): the thesis'
four minimum-jerk trajectories carried by a nominal simulated human (M 2 kg, D 40 N·s/m,
K 400 N/m) and the UR10e with a 1 m / 3 kg bar, under

(a) fixed damping, 2 / 5 / 10 / 20 / 40 N·s/m (admittance mass 3 kg, no predictor);
(b) variable damping (Bitz et al., thesis eq. 3.31 with Table 3.8's bounds b_ub 60,
    b_lb −20; ``(ẋẍ)max/min`` calibrated on the trajectory's own intent; admittance stiffness
    kept at 15 N/m), no predictor: with Table 3.8's centre ``b_c = 0`` and with ``b_c = 30``;
    the latter is the "variable damping" of (c);
(c) variable damping + each online intention predictor in :data:`PREDICTORS`; the best one
    (fewest unstable runs, then the lowest mean RMS force) is reported as (c); ``cv`` is the
    naive reference and each run's in-loop prediction error (x̂(t+H|t) against the TCP H
    samples later) is reported beside its force: does better prediction lower the force?
(d) the best combination we built: each configuration in :data:`BEST_CANDIDATES` runs on every
    trajectory (one configuration for all four) and the one with the lowest mean ratio of its
    RMS force to the trajectory's best fixed damping (stable runs only) is reported as (d).
(ref) :data:`REFERENCES`: fixed damping with the candidates' rotational admittance (neither a
    baseline nor a candidate).
(bounds) :data:`BOUNDS`: ground truth, never a candidate for (d): the human's *true* intended
    path ``x_h`` (``oracle``) and the *free-hand* motion ``x_f`` (``oracle-freehand``, along
    which the arm model's force on the object is zero) fed to the admittance with the bar's
    inertia fed forward — the floor a perfect predictor could reach.

(c) uses the pipeline's default prediction settings (gain 1, leak 2/s).

``mjt3`` (a 2 m triangle, beyond the arm's reach) is scaled by 0.25. The TCP speed limit is
1 m/s in every condition so that it never shapes the comparison (``mjt2`` asks for 0.49 m/s).
Writes ``assistance.md`` (the table), ``assistance.json`` and ``assistance.png``.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np

from ..outputs import make_folder, write_json, write_text

NAME = "assistance"
HELP = "compare fixed damping, variable damping, + intention predictor, best combination"
DESCRIPTION = __doc__

TRAJECTORIES = ("mjt1", "mjt2", "mjt3", "mjt4")
PREDICTORS = ("arx-thesis", "arx-online", "minjerk", "cv", "direct", "mix")
FIXED_DAMPING = (2.0, 5.0, 10.0, 20.0, 40.0)
SCALE = {"mjt3": 0.25}
KEYS = ("rms_interaction_force", "peak_interaction_force", "rms_tracking_error",
        "max_tcp_speed", "min_energy_tank", "stable")

BASE = {
    "seed": 0,
    "human": {"mass": 2.0, "damping": 40.0, "stiffness": 400.0},
    "object": {"kind": "bar", "length": 1.0, "mass": 3.0},
    "admittance": {"mass": 3.0, "damping": 20.0, "stiffness": 15.0},
    "limits": {"max_tcp_speed": 1.0, "max_tcp_acc": 5.0},
}


def _intent_range(preset: str) -> float:
    """Largest |ẋ ẍ| of the human's intended path (calibrates the variable damping)."""
    from ..trajectories import preset as get

    mj = get(preset)
    t = np.linspace(0, float(mj.times[-1]), 2000)
    v, a = mj.evaluate(t, order=1) * SCALE.get(preset, 1.0), mj.evaluate(t, order=2) * \
        SCALE.get(preset, 1.0)
    return float(np.max(np.abs(v * a)))


def _variable_damping(preset: str, b_c: float = 30.0) -> dict:
    p = _intent_range(preset)
    return {"name": "variable-damping", "use_stiffness": False,
            "settings": {"mass": 3.0, "b_c": b_c, "p_max": p, "p_min": -p}}


def conditions(preset: str) -> dict[str, dict]:
    """Scenario tables (on top of :data:`BASE`) of every condition for one trajectory."""
    out = {}
    for d in FIXED_DAMPING:
        out[f"fixed D={d:g}"] = {"admittance": {"damping": d}}
    out["variable damping, b_c 0 (Table 3.8)"] = {"estimator": _variable_damping(preset, 0.0)}
    vd = _variable_damping(preset)
    out["variable damping"] = {"estimator": vd}
    for p in PREDICTORS:
        out[f"variable damping + {p}"] = {
            "estimator": vd, "predictor": {"name": p, "horizon": 50, "gain": 1.0}}
    for label, tables in BEST_CANDIDATES.items():
        out[label] = tables
    for label, tables in REFERENCES.items():
        out[label] = tables
    for label, tables in BOUNDS.items():
        out[label] = tables
    return out


_FH = {"name": "oracle-freehand", "horizon": 50, "gain": 1.0, "leak": 0.0, "use": "rates"}
BOUNDS: dict[str, dict] = {
    "bound: oracle x_h (TRUE intended path) + inertia feedforward, M 3 kg, D 10, K 100": {
        "predictor": {"name": "oracle", "horizon": 50, "gain": 1.0, "leak": 0.0, "use": "rates"},
        "object": {"compensate_inertia": "predicted"},
        "admittance": {"mass": 3.0, "damping": 10.0, "stiffness": 100.0}},
    "bound: oracle-freehand (TRUE free-hand motion) + inertia feedforward, M 3 kg, D 10, K 100": {
        "predictor": _FH, "object": {"compensate_inertia": "predicted"},
        "admittance": {"mass": 3.0, "damping": 10.0, "stiffness": 100.0}},
    "bound: oracle-freehand (TRUE free-hand motion) + inertia feedforward, M 3 kg, D 60, K 1000": {
        "predictor": _FH, "object": {"compensate_inertia": "predicted"},
        "admittance": {"mass": 3.0, "damping": 60.0, "stiffness": 1000.0}},
}
"""Ground-truth rows (not candidates for (d)). ``oracle`` feeds the human's intended path
``x_h``; ``oracle-freehand`` the free-hand motion ``x_f`` (:class:`cocarry.system.components.
FreeHandOracle`), along which the arm model's force is exactly zero: the true floor."""

_FREE_ROT = {"rot_mass": 0.4, "rot_stiffness": 0.0, "rot_damping": 2.0}
_WEAK_ROT = {"rot_mass": 0.4, "rot_stiffness": 0.5, "rot_damping": 1.0}
_MJR = {"name": "minjerk-rates", "horizon": 50, "gain": 1.0, "leak": 0.0, "use": "rates",
        "settings": {"window": 0.5, "points": 25}}
BEST_CANDIDATES: dict[str, dict] = {
    "cand: minjerk-rates (0.5 s window), M 3 kg, D 10, K 0": {
        "predictor": _MJR, "admittance": {"mass": 3.0, "damping": 10.0, "stiffness": 0.0}},
    "cand: no force filter, M 1.5 kg, D 5 (no predictor)": {
        "sensor": {"filter_cutoff": 0.0}, "admittance": {"mass": 1.5, "damping": 5.0}},
    "cand: no force filter, M 1.5 kg, D 7, minjerk-rates (0.2 s) x0.5 + predicted inertia": {
        "predictor": {**_MJR, "gain": 0.5, "settings": {"window": 0.2, "points": 20}},
        "object": {"compensate_inertia": "predicted"}, "sensor": {"filter_cutoff": 0.0},
        "admittance": {"mass": 1.5, "damping": 7.0, "stiffness": 0.0}},
    "cand: as above + free rotation (rot M 0.4, K 0, D 2)": {
        "predictor": {**_MJR, "gain": 0.5, "settings": {"window": 0.2, "points": 20}},
        "object": {"compensate_inertia": "predicted"}, "sensor": {"filter_cutoff": 0.0},
        "admittance": {"mass": 1.5, "damping": 7.0, "stiffness": 0.0, **_FREE_ROT}},
    "cand: as above with M 1 kg": {
        "predictor": {**_MJR, "gain": 0.5, "settings": {"window": 0.2, "points": 20}},
        "object": {"compensate_inertia": "predicted"}, "sensor": {"filter_cutoff": 0.0},
        "admittance": {"mass": 1.0, "damping": 7.0, "stiffness": 0.0, **_FREE_ROT}},
    "cand: as above + weak rotational spring (rot K 0.5)": {
        "predictor": {**_MJR, "gain": 0.5, "settings": {"window": 0.2, "points": 20}},
        "object": {"compensate_inertia": "predicted"}, "sensor": {"filter_cutoff": 0.0},
        "admittance": {"mass": 1.0, "damping": 7.0, "stiffness": 0.0, **_WEAK_ROT,
                       "rot_damping": 2.0}},
    "cand: as above with D 10 and rot D 1": {
        "predictor": {**_MJR, "gain": 0.5, "settings": {"window": 0.2, "points": 20}},
        "object": {"compensate_inertia": "predicted"}, "sensor": {"filter_cutoff": 0.0},
        "admittance": {"mass": 1.0, "damping": 10.0, "stiffness": 0.0, **_WEAK_ROT}},
}
"""Candidates for (d); the assistance table marks the chosen one. "Free rotation": the
orientation admittance without its spring and with a lighter mass/damping, so the bar pivots
at the robot's grip under the human's sideways push instead of being held level. Without any
spring the bar's orientation drifts over a run; on ``mjt3`` (whose start corner has the wrist
joint q5 at 0.11 rad from its singularity) that drift carries the wrist through the
singularity on some noise seeds (``--ablations``, seed rows); the weak spring (0.5 N·m/rad)
brings the bar back level once the human stops pushing sideways."""

REFERENCES: dict[str, dict] = {
    "ref: fixed D=5 + free rotation (rot M 0.4, K 0, D 2)": {
        "admittance": {"damping": 5.0, **_FREE_ROT}},
    "ref: fixed D=5 + weak-spring rotation (rot M 0.4, K 0.5, D 1)": {
        "admittance": {"damping": 5.0, **_WEAK_ROT}},
}
"""Rows that are neither a baseline nor a candidate: the fixed damping with the candidates'
rotational admittances, to show how much of (d) the rotation alone gives."""


_LIGHT = {"sensor": {"filter_cutoff": 0.0}}
ABLATIONS: dict[str, dict] = {
    "fixed D=5 (baseline)": {"admittance": {"damping": 5.0}},
    "M 1 kg, D 2, 20 Hz filter": {"admittance": {"mass": 1.0, "damping": 2.0}},
    "M 1 kg, D 2, 5 Hz filter": {"admittance": {"mass": 1.0, "damping": 2.0},
                                 "sensor": {"filter_cutoff": 5.0}},
    "M 1 kg, D 2, 2 Hz filter": {"admittance": {"mass": 1.0, "damping": 2.0},
                                 "sensor": {"filter_cutoff": 2.0}},
    "M 1 kg, D 5, no filter": {**_LIGHT, "admittance": {"mass": 1.0, "damping": 5.0}},
    "M 1.5 kg, D 5, no filter": {**_LIGHT, "admittance": {"mass": 1.5, "damping": 5.0}},
    "M 1 kg, D 5, no filter, joint acceleration feedforward": {
        **_LIGHT, "admittance": {"mass": 1.0, "damping": 5.0},
        "robot": {"acceleration_feedforward": True}},
    "M 1 kg, D 5, no filter, PD gains x2": {
        **_LIGHT, "admittance": {"mass": 1.0, "damping": 5.0}, "robot": {"pd_gain_scale": 2.0}},
    "M 3 kg, D 5, commanded inertia compensation": {
        "admittance": {"damping": 5.0}, "object": {"compensate_inertia": "commanded"}},
}
_D_FINAL = BEST_CANDIDATES["cand: as above with M 1 kg"]
_REACH = {"limits": {**BASE["limits"], "workspace_radius": 1.3}}
ABLATIONS |= {
    "fixed D=2, reach limit 1.3 m": {"admittance": {"damping": 2.0}, **_REACH},
    "fixed D=5, reach limit 1.3 m": {"admittance": {"damping": 5.0}, **_REACH},
    "(d) without free rotation, reach limit 1.3 m": {
        **BEST_CANDIDATES["cand: no force filter, M 1.5 kg, D 7, minjerk-rates (0.2 s) x0.5 + "
                          "predicted inertia"], **_REACH},
    "previous (d) with D 9": {**_D_FINAL, "admittance": {**_D_FINAL["admittance"], "damping": 9.0}},
    "previous (d) with rot_damping 1": {**_D_FINAL, "admittance": {
        **_D_FINAL["admittance"], "rot_damping": 1.0}},
}
"""``--ablations``: the inner-loop / filter variants behind docs/system.md's reading of (d)."""
# noise-seed robustness: the table uses seed 0; the same rows on seeds 1 and 2
_D_NEW = BEST_CANDIDATES["cand: as above with D 10 and rot D 1"]
_REF_FREE = REFERENCES["ref: fixed D=5 + free rotation (rot M 0.4, K 0, D 2)"]


def _around_d(**over):
    """(d) with some admittance / predictor values changed (``predictor_gain`` = its gain)."""
    g = over.pop("predictor_gain", None)
    out = {**_D_NEW, "admittance": {**_D_NEW["admittance"], **over}}
    if g is not None:
        out["predictor"] = {**_D_NEW["predictor"], "gain": g}
    return out


# the neighbourhood of (d): the spring, the damping, the rotational damping, the predictor gain
ABLATIONS |= {
    "(d) with rot K 0": _around_d(rot_stiffness=0.0),
    "(d) with rot K 1": _around_d(rot_stiffness=1.0),
    "(d) with D 7": _around_d(damping=7.0),
    "(d) with D 14": _around_d(damping=14.0),
    "(d) with rot D 2": _around_d(rot_damping=2.0),
    "(d) with rot D 0.5": _around_d(rot_damping=0.5),
    "(d) with predictor gain 0.7": _around_d(predictor_gain=0.7),
    "(d) with predictor gain 0.9": _around_d(predictor_gain=0.9),
}
for _seed in (1, 2):
    ABLATIONS |= {
        f"fixed D=5 (baseline), seed {_seed}": {"admittance": {"damping": 5.0}, "seed": _seed},
        f"previous (d) (D 7, rot K 0, rot D 2), seed {_seed}": {**_D_FINAL, "seed": _seed},
        f"ref: fixed D=5 + free rotation, seed {_seed}": {**_REF_FREE, "seed": _seed},
        f"(d) (D 10, rot K 0.5, rot D 1), seed {_seed}": {**_D_NEW, "seed": _seed},
        f"(d) with rot K 0, seed {_seed}": {**_around_d(rot_stiffness=0.0), "seed": _seed},
    }


BEST_LABEL = "cand: as above with D 10 and rot D 1"
"""The configuration the assistance table reports as (d) (docs/system.md); the recorded-path
comparison (``cocarry experiment real-paths``) runs it against fixed damping."""


def _scenario(preset: str, label: str, tables: dict, trajectory: dict | None = None):
    """The scenario of one condition: :data:`BASE` + ``tables`` on the preset (or, with
    ``trajectory``, on that ``[trajectory]`` table, e.g. a recording)."""
    from ..system import scenario_from_dict

    raw = copy.deepcopy(BASE)
    raw["name"] = f"{preset} {label}"
    raw["trajectory"] = (copy.deepcopy(trajectory) if trajectory is not None
                         else {"preset": preset, "scale": SCALE.get(preset, 1.0)})
    for k, v in tables.items():   # tables merge key by key; top-level values (seed) replace
        raw[k] = {**raw.get(k, {}), **copy.deepcopy(v)} if isinstance(v, dict) else v
    return scenario_from_dict(raw, source=f"assistance:{preset}:{label}")


def _in_loop_rmse(run) -> float | None:
    """3-D RMSE [m] of the predictor's raw prediction ``x̂(t + H | t)`` against the TCP
    position ``H`` samples later in the closed loop (``None`` without a predictor)."""
    xh = np.asarray(run.log["x_hat"])
    H = int(run.scenario["predictor"]["horizon"])
    ok = np.all(np.isfinite(xh[:-H]), axis=1) if H > 0 and len(xh) > H else np.zeros(0, bool)
    if not ok.any():
        return None
    e = np.asarray(run.log["tcp"])[H:][ok] - xh[:-H][ok]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def run_all(trajectories=TRAJECTORIES, log=print) -> dict:
    """Run every condition on every trajectory; returns ``{traj: {condition: metrics}}``."""
    from ..system import run_scenario

    res: dict = {}
    for tr in trajectories:
        res[tr] = {}
        for label, tables in conditions(tr).items():
            t0 = time.perf_counter()
            run = run_scenario(_scenario(tr, label, tables))
            m = run.metrics
            res[tr][label] = {k: m[k] for k in KEYS} | {"fault": m["fault"],
                                                        "prediction_rmse": _in_loop_rmse(run)}
            log(f"  {tr} {label:32s} rms force {m['rms_interaction_force']:6.2f} N  "
                f"stable {m['stable']}  ({time.perf_counter() - t0:.1f} s)")
    return res


def summarise(res: dict) -> dict:
    """Pick (a) best fixed, (c) best predictor, and the reduction of (d) against (a)."""
    trajs = list(res)
    preds, unstable, pred_err = {}, {}, {}
    for p in PREDICTORS:
        label = f"variable damping + {p}"
        vals = [res[t][label] for t in trajs]
        preds[p] = float(np.mean([v["rms_interaction_force"] for v in vals]))
        unstable[p] = sum(not v["stable"] for v in vals)
        pe = [v.get("prediction_rmse") for v in vals if v["stable"]]
        pe = [v for v in pe if v is not None]
        pred_err[p] = float(np.mean(pe)) if pe else None
    # fewest unstable runs first, then the lowest mean RMS force
    best_pred = min(PREDICTORS, key=lambda p: (unstable[p], preds[p]))
    best_fixed = {}
    for t in trajs:
        fixed = {k: v for k, v in res[t].items() if k.startswith("fixed") and v["stable"]}
        best_fixed[t] = (min(fixed, key=lambda k: fixed[k]["rms_interaction_force"])
                         if fixed else None)

    def score(label):   # mean force ratio vs best fixed; an unstable run counts as inf
        r = []
        for t in trajs:
            m, bf = res[t][label], best_fixed[t]
            if not m["stable"] or bf is None:
                return (1, float("inf"))
            r.append(m["rms_interaction_force"] / res[t][bf]["rms_interaction_force"])
        return (0, float(np.mean(r)))

    cands = [k for k in res[trajs[0]] if k.startswith("cand")]
    best_label = min(cands, key=score)
    out = {"best_predictor": best_pred, "predictor_mean_rms": preds,
           "predictor_unstable_runs": unstable, "predictor_in_loop_rmse": pred_err,
           "best_combination": best_label,
           "candidate_mean_ratio": {c: score(c)[1] for c in cands}, "per_trajectory": {}}
    for t in trajs:
        bf = best_fixed[t]
        best = res[t][best_label]
        red = (1 - best["rms_interaction_force"] / res[t][bf]["rms_interaction_force"]
               if bf else float("nan"))
        out["per_trajectory"][t] = {
            "best_fixed": bf, "reduction_vs_best_fixed": red,
            "meets_40_percent": bool(bf and red >= 0.40 and best["stable"]),
        }
    return out


def table_markdown(res: dict, summ: dict) -> str:
    """The comparison table (one block per trajectory) and the verdict per trajectory."""
    bp = summ["best_predictor"]
    lines = ["| trajectory | condition | rms force [N] | peak force [N] | rms tracking [mm] | "
             "max TCP speed [m/s] | min tank [J] | stable |", "|---|---|---|---|---|---|---|---|"]
    for t, conds in res.items():
        for label, m in conds.items():
            tag = ""
            if label == f"variable damping + {bp}":
                tag = " **(c)**"
            elif label == summ["best_combination"]:
                tag = " **(d)**"
            elif label == summ["per_trajectory"][t]["best_fixed"]:
                tag = " (best fixed)"
            tank = m["min_energy_tank"]
            lines.append(
                f"| {t} | {label}{tag} | {m['rms_interaction_force']:.2f} | "
                f"{m['peak_interaction_force']:.2f} | {1000 * m['rms_tracking_error']:.1f} | "
                f"{m['max_tcp_speed']:.3f} | {'—' if tank is None else f'{tank:.2f}'} | "
                f"{'yes' if m['stable'] else 'no'} |")
    lines += ["", "| trajectory | best fixed damping | (d) vs best fixed, rms force | ≥ 40 % |",
              "|---|---|---|---|"]
    for t, s in summ["per_trajectory"].items():
        lines.append(f"| {t} | {s['best_fixed']} | {-100 * s['reduction_vs_best_fixed']:+.0f} % | "
                     f"{'yes' if s['meets_40_percent'] else 'no'} |")
    uns = summ["predictor_unstable_runs"]
    lines += ["", "(c) uses the predictor with the fewest unstable runs and then the lowest mean "
              f"RMS force under variable damping: **{bp}** (" + ", ".join(
                  f"{p}: mean {v:.2f} N, {uns[p]} unstable"
                  for p, v in summ["predictor_mean_rms"].items()) + ").",
              "", "In-loop prediction error (RMSE of x̂(t+H|t) against the TCP H samples later, "
              "mean over the stable runs) against the mean RMS force, variable damping: " +
              ", ".join(f"{p}: {'—' if e is None else f'{1e3 * e:.1f} mm'} / "
                        f"{summ['predictor_mean_rms'][p]:.2f} N"
                        for p, e in summ.get("predictor_in_loop_rmse", {}).items()) + ".",
              "", "(d) is the candidate with the lowest mean ratio of RMS force to the best fixed "
              "damping over the four trajectories (inf = unstable on one): " + ", ".join(
                  f"{c[6:]}: {v:.2f}" for c, v in summ["candidate_mean_ratio"].items()) + "."]
    return "\n".join(lines) + "\n"


def plot(res: dict, summ: dict, path: Path) -> Path:
    from ..plotting import plt, save

    trajs = list(res)
    labels = list(res[trajs[0]])
    fig, ax = plt.subplots(figsize=(11, 4.8))
    w = 0.8 / len(labels)
    cmap = plt.get_cmap("tab10")
    for j, lab in enumerate(labels):
        vals = [res[t][lab]["rms_interaction_force"] for t in trajs]
        hatch = [None if res[t][lab]["stable"] else "//" for t in trajs]
        for i, (v, h) in enumerate(zip(vals, hatch, strict=True)):
            ax.bar(i + (j - len(labels) / 2 + 0.5) * w, v, w, color=cmap(j % 10), hatch=h,
                   label=lab if i == 0 else None, edgecolor="k", lw=0.4)
    ax.set_xticks(range(len(trajs)), trajs)
    ax.set_ylabel("rms human force on the object [N]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    ax.set_title("Assistance: human effort per condition (hatched = not stable)")
    fig.tight_layout()
    return save(fig, path)


def add_arguments(parser):
    parser.add_argument("--out", default="runs/assistance", help="output folder")
    parser.add_argument("--trajectories", default=",".join(TRAJECTORIES),
                        help="comma-separated subset of mjt1..mjt4")
    parser.add_argument("--ablations", action="store_true",
                        help="run only the ABLATIONS variants (rms force per trajectory) and "
                             "write ablations.md")


def run(args) -> int:
    from ..errors import CocarryError
    from ..trajectories import preset_names

    trajs = [t.strip() for t in args.trajectories.split(",") if t.strip()]
    bad = [t for t in trajs if t not in preset_names()]
    if bad or not trajs:
        raise CocarryError(f"--trajectories: unknown {bad}; choose from {preset_names()}")
    out = Path(args.out)
    make_folder(out)
    t0 = time.perf_counter()
    if getattr(args, "ablations", False):
        from ..system import run_scenario

        lines = ["| variant | " + " | ".join(f"{t} rms force [N]" for t in trajs) + " |",
                 "|---|" + "---|" * len(trajs)]
        for label, tables in ABLATIONS.items():
            cells = []
            for t in trajs:
                m = run_scenario(_scenario(t, label, tables)).metrics
                cells.append(f"{m['rms_interaction_force']:.2f}"
                             + ("" if m["stable"] else " (unstable)"))
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
        write_text(out / "ablations.md", "\n".join(lines) + "\n")
        print(f"assistance: wrote {out}/ablations.md in {time.perf_counter() - t0:.0f} s")
        return 0
    print(f"assistance: {len(trajs)} trajectories x {len(conditions(trajs[0]))} conditions")
    res = run_all(trajs)
    summ = summarise(res)
    md = table_markdown(res, summ)
    write_text(out / "assistance.md", md)
    write_json(out / "assistance.json", {"results": res, "summary": summ})
    plot(res, summ, out / "assistance.png")
    print(md)
    print(f"assistance: wrote {out}/assistance.md, .json, .png in "
          f"{time.perf_counter() - t0:.0f} s")
    return 0
