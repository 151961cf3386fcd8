"""``cocarry experiment real-paths``: the full system on recorded human hand paths.

The thesis ran its chapter-6 test only on minimum-jerk trajectories. Here each recording given
(``--input FILE... --format thesis --rate 50``) becomes the simulated human's **intended** hand
path (``[trajectory] recording``; :class:`cocarry.trajectories.recorded.RecordedPath`), while
the human's arm impedance, the 1 m / 3 kg bar and the UR10e stay simulated. Per recording:

1. **the chapter-6 test**: the demo configuration (``scenarios/thesis_ch6.toml``: ARX, variable
   damping) and the best assistance configuration (d) of ``cocarry experiment assistance``
   (:data:`cocarry.experiments.assistance.BEST_LABEL`, run with the demo's 0.5 m/s TCP speed
   limit): stability, the human's rms/peak force, the tracking error, the measured TCP speed
   against its limit and the intention predictor's error **in closed loop** (the prediction
   ``x̂(t)`` of the TCP at ``t + H dt`` against the TCP's position then, next to the error of
   predicting no motion); a run folder with the figures like thesis Figs. 6.1–6.4 for each;
2. **the assistance comparison** on the recording: fixed damping D = 2…40 N·s/m with (d)'s
   rotational admittance (the same rotation on both sides) and with the nominal one, against
   (d); the assistance experiment's base scenario (1 m/s speed limit, so that it never shapes
   the comparison).

Part 1 also runs the demo with constant damping (D = 30 N·s/m instead of the variable damping)
and measures the largest TCP speed from 1 s after the human stopped to the end of the run
(``--settle``, 4 s by default): whether the robot comes to rest when the human does.

``--interpolants`` instead measures the resampling: a cubic spline, PCHIP, a smoothing spline
(GCV) and the Gaussian-smoothed linear interpolant at several σ, on a synthetic jittered 50 Hz
recording of a known minimum-jerk path (errors against the analytic path) and on the given
recordings (velocity content above 6 Hz, peak acceleration, overshoot beyond the data, speed
against the data's local slopes). Writes ``real_paths.md`` / ``.json`` (or ``interpolants.md``
and ``interpolants.png``).
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import numpy as np

NAME = "real-paths"
HELP = "the chapter-6 test and the assistance comparison on recorded hand paths"
DESCRIPTION = __doc__

DEFAULT_INPUTS = ("../shared/data/thesis/physical_traj_1.csv",
                  "../shared/data/thesis/physical_traj_2.csv")
FIXED_DAMPING = (2.0, 5.0, 10.0, 20.0, 40.0)
SPEED_LIMIT = 0.5            # the demo's limit, also used for (d) in part 1


def trajectory_table(path, fmt="auto", rate=None, trim=None, scale=1.0,
                     settle: float | None = None) -> dict:
    """The ``[trajectory]`` table of a recording (``settle``: rest after it [s], default the
    configuration's)."""
    tr = {"recording": str(Path(path).resolve()), "format": fmt, "scale": scale}
    if settle is not None:
        tr["settle"] = float(settle)
    if rate is not None:
        tr["rate"] = float(rate)
    if trim is not None:
        tr["trim"] = [float(trim[0]), float(trim[1])]
    return tr


def configurations(traj: dict, ablation: bool = False) -> dict:
    """The chapter-6 test's scenarios on a recording: ``demo`` and ``best (d)``; with
    ``ablation`` also the demo with constant damping (its admittance's D = 30 N·s/m instead of
    the variable damping)."""
    from ..system import builtin_scenario, scenario_from_dict
    from . import assistance as A

    raw = builtin_scenario("thesis-ch6").to_dict()
    raw["trajectory"] = {"start_delay": raw["trajectory"]["start_delay"],
                         "settle": raw["trajectory"]["settle"], **traj}
    raw["name"] = "demo (thesis-ch6)"
    out = {"demo": scenario_from_dict(raw, source=f"real-paths:demo:{traj['recording']}")}
    if ablation:
        raw = copy.deepcopy(raw)
        raw["estimator"] = {"name": "constant"}
        raw["name"] = "demo with constant damping"
        out["demo, constant D 30"] = scenario_from_dict(
            raw, source=f"real-paths:demo-constant:{traj['recording']}")
    best_tables = copy.deepcopy(A.BEST_CANDIDATES[A.BEST_LABEL])
    best_tables["limits"] = {**A.BASE["limits"], "max_tcp_speed": SPEED_LIMIT}
    out["best (d)"] = A._scenario("recording", "best (d)", best_tables, trajectory=traj)
    return out


def speed_after_stop(log: dict, dt: float, after: float = 1.0) -> dict:
    """When the human's intended hand last moved faster than 1 cm/s (``t_stop``) and the
    largest measured TCP speed from ``t_stop + after`` s to the end of the run (``None`` when
    the run ends earlier): does the robot come to rest when the human stops?"""
    t = log["t"]
    hs = np.linalg.norm(np.gradient(log["hand_intended"], dt, axis=0), axis=1)
    moving = np.flatnonzero(hs > 0.01)
    t_stop = float(t[moving[-1]]) if moving.size else float(t[0])
    sp = np.linalg.norm(np.gradient(log["tcp"], dt, axis=0), axis=1)
    k = t >= t_stop + after
    return {"t_stop": t_stop, "window": float(t[-1] - t_stop - after) if k.any() else 0.0,
            "max_speed": float(sp[k].max()) if k.any() else None}


def assistance_conditions() -> dict[str, dict]:
    """Fixed damping with (d)'s rotation and with the nominal rotation, and (d) itself."""
    from . import assistance as A

    best = A.BEST_CANDIDATES[A.BEST_LABEL]
    rot = {k: v for k, v in best["admittance"].items() if k.startswith("rot_")}
    out = {}
    for d in FIXED_DAMPING:
        out[f"fixed D={d:g}, (d)'s rotation"] = {"admittance": {"damping": d, **rot}}
    for d in FIXED_DAMPING:
        out[f"fixed D={d:g}, nominal rotation"] = {"admittance": {"damping": d}}
    out["(d) " + A.BEST_LABEL[6:]] = copy.deepcopy(best)
    return out


def predictor_error(log: dict, horizon: int) -> dict:
    """The prediction ``x̂(t)`` (of the TCP at ``t + horizon`` cycles) against the measured TCP
    then, over the cycles with a finite prediction: RMS and max [m], and the same for the
    no-motion prediction ``x̂ = x(t)`` over the same cycles."""
    xh, p = log["x_hat"], log["tcp"]
    n = len(p)
    if horizon < 1 or n <= horizon:
        return {"rms": None, "max": None, "rms_hold": None, "samples": 0}
    k = np.arange(n - horizon)
    ok = np.all(np.isfinite(xh[k]), axis=1)
    if not ok.any():
        return {"rms": None, "max": None, "rms_hold": None, "samples": 0}
    k = k[ok]
    e = np.linalg.norm(xh[k] - p[k + horizon], axis=1)
    e0 = np.linalg.norm(p[k] - p[k + horizon], axis=1)
    return {"rms": float(np.sqrt(np.mean(e * e))), "max": float(e.max()),
            "rms_hold": float(np.sqrt(np.mean(e0 * e0))), "samples": int(k.size)}


_FOLDERS = {"demo": "demo", "demo, constant D 30": "demo-constant", "best (d)": "best"}
_KEYS = ("stable", "fault", "rms_interaction_force", "peak_interaction_force",
         "rms_tracking_error", "peak_tracking_error", "max_tcp_speed", "tcp_speed_limit",
         "speed_limited_fraction", "min_energy_tank", "settled_at_end", "engine")


def run_recording(traj: dict, out: Path | None, figures: bool = True, log=print,
                  ablation: bool = True) -> dict:
    """Part 1 on one recording: each configuration's metrics, predictor error and TCP speed
    after the human stopped (and their run folders with figures under ``out``)."""
    from ..system import run_scenario, write_run

    res = {}
    for label, scen in configurations(traj, ablation).items():
        t0 = time.perf_counter()
        r = run_scenario(scen)
        m = {k: r.metrics.get(k) for k in _KEYS}
        m["predictor"] = scen["predictor"]["name"]
        m["predictor_error"] = predictor_error(r.log, scen["predictor"]["horizon"])
        m["horizon"] = scen["predictor"]["horizon"]
        m["path"] = scen.intended_path().meta
        q = r.log["tcp_quat"]
        dot = np.abs(q @ q[0]).clip(0.0, 1.0)
        m["max_rotation_deg"] = float(np.degrees(2.0 * np.arccos(dot)).max())
        m["after_stop"] = speed_after_stop(r.log, scen.dt)
        if out is not None:
            folder = out / _FOLDERS[label]
            write_run(r, folder, plots=figures, csv=False)
            m["run_folder"] = str(folder)
        res[label] = m
        log(f"  {label:18s} stable {m['stable']}  rms force {m['rms_interaction_force']:.2f} N"
            f"  max TCP speed {m['max_tcp_speed']:.3f} m/s ({time.perf_counter() - t0:.1f} s)")
    return res


def run_assistance(traj: dict, log=print) -> dict:
    """Part 2 on one recording: every condition's metrics."""
    from ..system import run_scenario
    from . import assistance as A

    res = {}
    for label, tables in assistance_conditions().items():
        m = run_scenario(A._scenario("recording", label, tables, trajectory=traj)).metrics
        res[label] = {k: m[k] for k in A.KEYS} | {"fault": m["fault"]}
        log(f"  {label:40s} rms force {m['rms_interaction_force']:6.2f} N  stable {m['stable']}")
    return res


def summarise_assistance(res: dict) -> dict:
    """Best stable fixed damping (per rotation setting) and (d)'s change of rms force."""
    d_label = next(k for k in res if k.startswith("(d)"))
    d = res[d_label]
    out = {"best": d_label}
    for rot in ("(d)'s rotation", "nominal rotation"):
        fixed = {k: v for k, v in res.items() if k.endswith(rot) and v["stable"]}
        if not fixed:
            out[rot] = {"best_fixed": None, "change": None}
            continue
        bf = min(fixed, key=lambda k: fixed[k]["rms_interaction_force"])
        change = (d["rms_interaction_force"] / fixed[bf]["rms_interaction_force"] - 1
                  if d["stable"] else None)
        out[rot] = {"best_fixed": bf, "change": change}
    return out


def _speed(a):
    return "—" if a["max_speed"] is None else f"{a['max_speed']:.3f} (over {a['window']:.1f} s)"


def _mm(x):
    return "—" if x is None else f"{1000 * x:.1f}"


def markdown(results: dict, args_line: str) -> str:
    """The tables of both parts, one row per recording and configuration."""
    lines = ["# real-paths: the full system on recorded hand paths", "",
             f"`{args_line}`", "",
             "## Chapter-6 test (demo configuration and best assistance configuration (d))", "",
             "| recording | configuration | stable | rms / peak human force [N] | rms / peak "
             "tracking error [mm] | max TCP speed / limit [m/s] | speed-limited cycles | "
             "object's max rotation [deg] | max TCP speed from 1 s after the human stopped "
             "[m/s] | predictor: rms / max error [mm] (no-motion prediction: rms) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for rec, r in results.items():
        for label, m in r["chapter6"].items():
            pe = m["predictor_error"]
            pred = (f"{m['predictor']} (H {m['horizon']}): {_mm(pe['rms'])} / {_mm(pe['max'])} "
                    f"({_mm(pe['rms_hold'])})" if pe["samples"] else "—")
            lines.append(
                f"| {rec} | {label} | {'yes' if m['stable'] else 'no: ' + m['fault']} | "
                f"{m['rms_interaction_force']:.2f} / {m['peak_interaction_force']:.2f} | "
                f"{_mm(m['rms_tracking_error'])} / {_mm(m['peak_tracking_error'])} | "
                f"{m['max_tcp_speed']:.3f} / {m['tcp_speed_limit']:g} | "
                f"{100 * m['speed_limited_fraction']:.1f} % | {m['max_rotation_deg']:.1f} | "
                f"{_speed(m['after_stop'])} | {pred} |")
    lines += ["", "Paths:", ""]
    for rec, r in results.items():
        p = next(iter(r["chapter6"].values()))["path"]
        lines.append(f"* {rec}: {p['samples']} samples over {p['recording_duration']:.2f} s "
                     f"({p['format']}, rate {p['rate_hz']} Hz), {p['stale_rows_dropped']} stale "
                     f"leading rows dropped (their joints {p['stale_joint_jump']:.2f} rad "
                     f"off the next row's, their TCP positions within "
                     f"{1000 * p['stale_rows_distance']:.3f} mm of the first kept row's; from "
                     f"there on the joints change by at most {p['max_joint_step_after']:.3f} "
                     f"rad per row), trim {p['trim']}, scale {p['scale']:g}")
    if any("assistance" in r for r in results.values()):
        lines += ["", "## Assistance on the recorded paths", "",
                  "| recording | condition | rms force [N] | peak force [N] | rms tracking [mm] "
                  "| max TCP speed [m/s] | stable |", "|---|---|---|---|---|---|---|"]
        for rec, r in results.items():
            if "assistance" not in r:
                continue
            s = r["assistance_summary"]
            for label, m in r["assistance"].items():
                tag = (" **(best fixed, same rotation)**" if label == s["(d)'s rotation"][
                    "best_fixed"] else " (best fixed, nominal rotation)" if label == s[
                    "nominal rotation"]["best_fixed"] else "")
                lines.append(f"| {rec} | {label}{tag} | {m['rms_interaction_force']:.2f} | "
                             f"{m['peak_interaction_force']:.2f} | "
                             f"{_mm(m['rms_tracking_error'])} | {m['max_tcp_speed']:.3f} | "
                             f"{'yes' if m['stable'] else 'no'} |")
        lines += ["", "| recording | (d) vs best fixed damping with (d)'s rotation | (d) vs best "
                  "fixed damping with the nominal rotation |", "|---|---|---|"]
        for rec, r in results.items():
            if "assistance" not in r:
                continue
            s = r["assistance_summary"]
            cells = []
            for rot in ("(d)'s rotation", "nominal rotation"):
                c = s[rot]
                cells.append("—" if c["change"] is None else
                             f"{100 * c['change']:+.0f} % (vs {c['best_fixed'].split(',')[0]})")
            lines.append(f"| {rec} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- interpolants
def _interpolants(sigmas=(0.02, 0.03, 0.04, 0.06)):
    """name -> builder(t, x) -> (position(t), velocity(t), acceleration(t)) on the data's
    clock."""
    from scipy.interpolate import CubicSpline, PchipInterpolator, make_smoothing_spline

    from ..trajectories.recorded import RecordedPath

    def scipy_like(f):
        return (lambda tt: f(tt), lambda tt: f(tt, 1), lambda tt: f(tt, 2))

    def smoothing_spline(t, x):
        fs = [make_smoothing_spline(t, x[:, i]) for i in range(x.shape[1])]
        return tuple((lambda tt, o=o: np.column_stack([f(tt, o) for f in fs])) for o in range(3))

    def gauss(s):
        def build(t, x):
            p = RecordedPath(t, x, s)
            c = p.pad - t[0]
            return (lambda tt: p.evaluate(tt + c) + x[0], lambda tt: p.evaluate(tt + c, 1),
                    lambda tt: p.evaluate(tt + c, 2))
        return build

    out = {"cubic spline (not-a-knot)": lambda t, x: scipy_like(CubicSpline(t, x)),
           "PCHIP": lambda t, x: scipy_like(PchipInterpolator(t, x)),
           "smoothing spline (GCV)": smoothing_spline}
    for s in sigmas:
        out[f"Gaussian-smoothed linear, σ {1000 * s:g} ms"] = gauss(s)
    return out


def synthetic_recording(seed: int, rate: float = 50.0, jitter: float = 0.002,
                        noise: float = 2e-5):
    """A known minimum-jerk hand path (two reaches of 0.52 and 0.41 m, peak speed 0.39 m/s, like
    the thesis recordings at 50 Hz) sampled at ``rate`` Hz at jittered instants ``k/rate +
    e_k`` (``e_k`` ~ N(0, ``jitter``), not accumulating; the recorder's implied sample intervals
    scatter by 2.4–2.7 ms with a lag-1 correlation of −0.3/−0.4, docs/real_paths.md) plus
    position noise: returns the trajectory and ``t = k/rate``, ``x`` as a recorder without
    timestamps would store them."""
    from ..trajectories import MinimumJerkTrajectory

    mj = MinimumJerkTrajectory(np.array([[0, 0, 0], [0.15, 0.5, 0.01], [0.15, 0.5, 0.01],
                                         [-0.05, 0.1, 0.0]]), np.array([0, 2.5, 3.5, 5.5]))
    rng = np.random.default_rng(seed)
    n = int(round(5.5 * rate)) + 1
    t = np.arange(n) / rate
    te = np.sort(np.clip(t + rng.normal(0.0, jitter, n), 0.0, 5.5))
    return mj, t, mj.evaluate(te) + rng.normal(0.0, noise, (n, 3))


def interpolant_table(inputs, fmt="thesis", rate=50.0, seeds=range(5)) -> dict:
    """The measurement behind the choice of interpolant (see the module docstring)."""
    from ..trajectories.recorded import load_recorded_path

    res: dict = {"synthetic": {}, "recordings": {}}
    builders = _interpolants()
    for seed in seeds:
        mj, t, x = synthetic_recording(seed)
        tt = np.arange(0.5, 5.0, 0.002)
        xt, vt = mj.evaluate(tt), mj.evaluate(tt, 1)
        for name, build in builders.items():
            f, fv, fa = build(t, x)
            r = res["synthetic"].setdefault(name, {"pos": 0.0, "vel": 0.0, "acc": 0.0})
            r["pos"] = max(r["pos"], float(np.linalg.norm(f(tt) - xt, axis=1).max()))
            r["vel"] = max(r["vel"], float(np.linalg.norm(fv(tt) - vt, axis=1).max()))
            r["acc"] = max(r["acc"], float(np.linalg.norm(fa(tt), axis=1).max()))
    res["synthetic_true_peak_acc"] = float(np.linalg.norm(mj.evaluate(tt, 2), axis=1).max())
    for path in inputs:
        rec = load_recorded_path(path, fmt, rate)
        t, x = rec.knots - rec.pad, rec.samples
        tt = np.arange(t[0], t[-1], 0.002)
        k = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        slope = np.linalg.norm(np.diff(x, axis=0), axis=1) / np.diff(t)
        w = 5                                     # ±0.1 s at 50 Hz
        smax = np.array([slope[max(0, i - w):i + w + 1].max() for i in range(len(slope))])
        lo = np.array([x[max(0, i - w):i + w + 2].min(0) for i in range(len(t) - 1)])
        hi = np.array([x[max(0, i - w):i + w + 2].max(0) for i in range(len(t) - 1)])
        fr = np.fft.rfftfreq(len(tt), 0.002)
        rows = {}
        for name, build in builders.items():
            f, fv, fa = build(t, x)
            xv, v = f(tt), fv(tt)
            V = np.fft.rfft(v - v.mean(axis=0), axis=0)
            sp = np.linalg.norm(v, axis=1)
            rows[name] = {
                "hf_share": float(np.sqrt(np.sum(np.abs(V[fr > 6.0]) ** 2)
                                          / np.sum(np.abs(V) ** 2))),
                "peak_speed": float(sp.max()),
                "peak_acc": float(np.linalg.norm(fa(tt), axis=1).max()),
                "overshoot": float(np.maximum(np.maximum(lo[k] - xv, xv - hi[k]), 0).max()),
                "speed_over_slope": float(np.max(sp / np.maximum(smax[k], 1e-9))),
            }
        res["recordings"][Path(path).name] = rows
        res.setdefault("intervals", {})[Path(path).name] = implied_intervals(t, x)
    return res


def implied_intervals(t, x, min_speed: float = 0.15) -> dict:
    """The recorder's jitter, seen in the data: while the hand moves faster than ``min_speed``
    [m/s], each step ``Δx_k`` projected on the locally smoothed step (a Gaussian of 2 samples)
    gives the interval it actually took, as a multiple of the nominal one. Returns the
    intervals' standard deviation [s] and their lag-1 correlation (−0.5 for independent
    per-sample timing errors that do not accumulate, 0 for independent intervals)."""
    from scipy.ndimage import gaussian_filter1d

    h = float(np.median(np.diff(t)))
    dp = np.diff(x, axis=0)
    sm = gaussian_filter1d(dp, 2.0, axis=0, mode="nearest")
    n2 = np.sum(sm * sm, axis=1)
    moving = np.sqrt(n2) > min_speed * h
    r = np.sum(dp * sm, axis=1)[moving] / n2[moving]
    e = r - 1.0
    return {"interval_std": float(h * r.std()), "lag1": float(np.corrcoef(e[:-1], e[1:])[0, 1]),
            "steps": int(moving.sum())}


def interpolant_markdown(res: dict, args_line: str) -> str:
    """The interpolant comparison as Markdown."""
    lines = ["# Resampling a recorded path: interpolants compared", "", f"`{args_line}`", "",
             "Synthetic 50 Hz recording of a known minimum-jerk path (two reaches, peak speed "
             "0.39 m/s), instants jittered by N(0, 2 ms), 0.02 mm position noise; worst of 5 "
             "seeds, 0.5 s from the ends:", "",
             "| interpolant | max position error [mm] | max velocity error [cm/s] | peak "
             f"acceleration [m/s²] (true {res['synthetic_true_peak_acc']:.2f}) |",
             "|---|---|---|---|"]
    for name, r in res["synthetic"].items():
        lines.append(f"| {name} | {1000 * r['pos']:.2f} | {100 * r['vel']:.2f} | "
                     f"{r['acc']:.2f} |")
    lines += ["", "The recorder's jitter (implied sample intervals while the hand moves faster "
              "than 0.15 m/s, `implied_intervals`):", "",
              "| recording | steps | interval std [ms] | lag-1 correlation |", "|---|---|---|---|"]
    for rec, iv in res.get("intervals", {}).items():
        lines.append(f"| {rec} | {iv['steps']} | {1000 * iv['interval_std']:.2f} | "
                     f"{iv['lag1']:+.2f} |")
    _, t_s, x_s = synthetic_recording(0)
    iv = implied_intervals(t_s, x_s)
    lines.append(f"| synthetic (seed 0) | {iv['steps']} | {1000 * iv['interval_std']:.2f} | "
                 f"{iv['lag1']:+.2f} |")
    for rec, rows in res["recordings"].items():
        lines += ["", f"{rec}:", "",
                  "| interpolant | velocity content above 6 Hz | peak speed [m/s] | peak "
                  "acceleration [m/s²] | overshoot beyond the samples within ±0.1 s [mm] | max "
                  "speed / fastest sample slope within ±0.1 s |", "|---|---|---|---|---|---|"]
        for name, r in rows.items():
            lines.append(f"| {name} | {100 * r['hf_share']:.1f} % | {r['peak_speed']:.3f} | "
                         f"{r['peak_acc']:.2f} | {1000 * r['overshoot']:.3f} | "
                         f"{r['speed_over_slope']:.2f} |")
    return "\n".join(lines) + "\n"


def interpolant_figure(path, fmt, rate, out: Path) -> Path:
    """Speed of a recording through a cubic spline and the default Gaussian interpolant."""
    from ..plotting import plt, save
    from ..trajectories.recorded import DEFAULT_SMOOTHING, load_recorded_path

    rec = load_recorded_path(path, fmt, rate)
    t, x = rec.knots - rec.pad, rec.samples
    b = _interpolants((DEFAULT_SMOOTHING,))
    tt = np.arange(t[0], t[-1], 0.002)
    fig, ax = plt.subplots(figsize=(10, 4))
    mid = 0.5 * (t[1:] + t[:-1])
    ax.plot(mid, np.linalg.norm(np.diff(x, axis=0), axis=1) / np.diff(t), "k.", ms=3,
            label="per-sample speed of the recording")
    for name, color in (("cubic spline (not-a-knot)", "tab:red"),
                        (f"Gaussian-smoothed linear, σ {1000 * DEFAULT_SMOOTHING:g} ms",
                         "tab:blue")):
        ax.plot(tt, np.linalg.norm(b[name](t, x)[1](tt), axis=1), color=color, lw=1.2,
                label=name)
    ax.set_xlabel("time [s] (at the assumed rate)")
    ax.set_ylabel("hand speed [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{Path(path).name} at {rate:g} Hz: speed of the resampled path")
    fig.tight_layout()
    return save(fig, out)


# --------------------------------------------------------------------------- CLI
def add_arguments(parser):
    parser.add_argument("--input", nargs="+", default=None, metavar="FILE",
                        help="recordings (default: the thesis' physical_traj_1/2.csv in "
                             "../shared/data/thesis, when present)")
    parser.add_argument("--format", default="auto", choices=("auto", "project", "thesis"),
                        help="format of the recordings (default: by header)")
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate [Hz] of recordings without timestamps (thesis: 50)")
    parser.add_argument("--trim", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                        help="keep each recording's samples from T0 to T1 s")
    parser.add_argument("--scale", type=float, default=1.0, help="scale of the paths")
    parser.add_argument("--settle", type=float, default=4.0,
                        help="rest simulated after each recording [s] (does the robot come "
                             "to rest?)")
    parser.add_argument("--out", default="runs/real-paths", help="output folder")
    parser.add_argument("--no-assistance", action="store_true",
                        help="skip the assistance comparison (part 2)")
    parser.add_argument("--no-figures", action="store_true", help="skip the run figures")
    parser.add_argument("--interpolants", action="store_true",
                        help="only compare the resampling interpolants (interpolants.md)")


def run(args) -> int:
    import sys

    from ..errors import CocarryError

    inputs = args.input
    if inputs is None:
        inputs = [p for p in DEFAULT_INPUTS if Path(p).exists()]
        if not inputs:
            raise CocarryError("real-paths: no recordings given (--input FILE...) and the "
                               "thesis recordings are not in ../shared/data/thesis")
        if args.rate is None and args.format in ("auto", "thesis"):
            args.rate = 50.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    line = "cocarry experiment real-paths " + " ".join(sys.argv[3:]) if len(sys.argv) > 3 \
        else "cocarry experiment real-paths"
    t0 = time.perf_counter()
    if args.interpolants:
        res = interpolant_table(inputs, args.format, args.rate)
        md = interpolant_markdown(res, line)
        (out / "interpolants.md").write_text(md)
        (out / "interpolants.json").write_text(json.dumps(res, indent=2) + "\n")
        interpolant_figure(inputs[0], args.format, args.rate, out / "interpolants.png")
        print(md)
        print(f"real-paths: wrote {out}/interpolants.md, .json, .png in "
              f"{time.perf_counter() - t0:.0f} s")
        return 0
    results = {}
    for path in inputs:
        name = Path(path).stem
        traj = trajectory_table(path, args.format, args.rate, args.trim, args.scale,
                                args.settle)
        print(f"{name}:")
        results[name] = {"chapter6": run_recording(traj, out / name,
                                                   figures=not args.no_figures)}
        if not args.no_assistance:
            a = run_assistance(traj)
            results[name]["assistance"] = a
            results[name]["assistance_summary"] = summarise_assistance(a)
    md = markdown(results, line)
    (out / "real_paths.md").write_text(md)
    (out / "real_paths.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    print(md)
    print(f"real-paths: wrote {out}/real_paths.md, .json and the run folders in "
          f"{time.perf_counter() - t0:.0f} s")
    return 0 if all(m["stable"] for r in results.values()
                    for m in r["chapter6"].values()) else 1
