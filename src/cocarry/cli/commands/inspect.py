"""``cocarry inspect``: facts about a recording (rate, speeds, sensor noise, frames)."""

from __future__ import annotations

NAME = "inspect"
HELP = "report a recording's implied speeds per sample rate, sensor noise/bias and frame check"
DESCRIPTION = """\
Print what a recording says about itself: its length, the hand speeds and movement durations it
implies at candidate sample rates (the thesis recorder stored no timestamps), the force sensor's
noise and bias over the untouched resting segments, and the correlation of force with velocity in
the TCP frame (as recorded) and in the base frame (after conversion).

With several files the sensor noise is also pooled over all of their resting segments.

example:
  cocarry inspect ../shared/data/thesis/physical_traj_1.csv --format thesis
  cocarry inspect ../shared/data/thesis/physical_traj_*.csv --format thesis
"""

CANDIDATE_RATES = (500.0, 125.0, 100.0, 50.0, 25.0)


def add_arguments(parser):
    parser.add_argument("file", nargs="+", help="trajectory file(s)")
    parser.add_argument("--format", choices=("auto", "project", "thesis"), default="auto")
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate for thesis files (default: report candidates)")
    parser.add_argument("--json", help="also write the report as JSON")


def inspect_trajectory(traj, rates=CANDIDATE_RATES) -> dict:
    """The report printed by ``cocarry inspect`` as a dict (see module docstring)."""
    import numpy as np

    from ...trajectories import measure_sensor_noise

    step = np.linalg.norm(np.diff(traj.position, axis=0), axis=1)
    moving = step > 5e-4  # > 0.5 mm per sample
    report = {"n_samples": traj.n_samples, "path_length_m": float(step.sum()),
              "step_median_m": float(np.median(step[moving])) if moving.any() else 0.0,
              "step_max_m": float(step.max()), "rates": {}}
    for rate in rates:
        report["rates"][f"{rate:g}"] = {
            "duration_s": traj.n_samples / rate,
            "median_moving_speed_mps": report["step_median_m"] * rate,
            "peak_speed_mps": report["step_max_m"] * rate,
        }
    f_raw = None
    if all(k in traj.extras for k in ("fx_tcp", "fy_tcp", "fz_tcp")):
        f_raw = np.column_stack([traj.extras[k] for k in ("fx_tcp", "fy_tcp", "fz_tcp")])
    if traj.force is not None:
        try:
            noise = measure_sensor_noise(f_raw if f_raw is not None else traj.force,
                                         traj.position)
            report["sensor_noise"] = {
                "frame": "tcp" if f_raw is not None else "file",
                "std_N": noise["std"].tolist(), "lag1": noise["lag1"].tolist(),
                "bias_N": noise["bias"].tolist(), "segments": noise["segments"],
                "n_samples": noise["n_samples"]}
        except ValueError as exc:
            report["sensor_noise"] = {"error": str(exc)}
        v = np.gradient(traj.position, axis=0)
        def corr(f):  # None for an axis that does not move or has constant force
            return [float(np.corrcoef(f[:, i], v[:, i])[0, 1])
                    if np.std(f[:, i]) > 0 and np.std(v[:, i]) > 0 else None for i in range(3)]

        report["force_velocity_correlation"] = {"base": corr(traj.force)}
        if f_raw is not None:
            report["force_velocity_correlation"]["tcp"] = corr(f_raw)
    return report


def _fmt(xs) -> str:
    return "/".join(f"{x:.2f}" for x in xs)


def _noise_line(noise: dict) -> str:
    return (f"sensor noise at rest ({noise['frame']} frame, {noise['n_samples']} samples): "
            f"std {_fmt(noise['std_N'])} N, lag-1 corr {_fmt(noise['lag1'])}, bias "
            + "; ".join(_fmt(b) for b in noise["bias_N"]) + " N")


def run(args) -> int:
    import numpy as np

    from ..._validation import positive
    from ...outputs import check_writable
    from ...trajectories import measure_sensor_noise_pooled, read_trajectory
    from ...trajectories.trajectory import detect_format
    from .._common import write_json

    if args.rate is not None:
        positive(args.rate, "--rate")
    if args.json:
        check_writable(args.json)
    reports, pool = {}, []
    for path in args.file:
        fmt = detect_format(path) if args.format == "auto" else args.format
        if fmt == "thesis":
            # no timestamps: read at a nominal rate, then report every candidate (or the given)
            traj = read_trajectory(path, "thesis", args.rate or 500.0)
            rates = (args.rate,) if args.rate else CANDIDATE_RATES
        else:
            traj = read_trajectory(path, "project", args.rate)
            rates = (traj.rate,)
        rep = inspect_trajectory(traj, rates)
        reports[path] = rep
        print(f"{path}: {rep['n_samples']} samples, path {rep['path_length_m']:.3f} m, "
              f"median step while moving {rep['step_median_m'] * 1e3:.2f} mm/sample")
        for rate, r in rep["rates"].items():
            print(f"  at {rate:>4} Hz: duration {r['duration_s']:6.1f} s, median speed "
                  f"{r['median_moving_speed_mps']:.3f} m/s, peak {r['peak_speed_mps']:.2f} m/s")
        noise = rep.get("sensor_noise")
        if noise and "std_N" in noise:
            print("  " + _noise_line(noise))
            raw = [traj.extras.get(k) for k in ("fx_tcp", "fy_tcp", "fz_tcp")]
            f = np.column_stack(raw) if all(r is not None for r in raw) else traj.force
            pool.append((noise["frame"], f, traj.position))
        elif noise:
            print(f"  sensor noise: {noise['error']}")
        if "force_velocity_correlation" in rep:
            for frame, c in rep["force_velocity_correlation"].items():
                print(f"  corr(force, velocity) per axis, {frame} frame: "
                      + ", ".join("n/a" if x is None else f"{x:+.2f}" for x in c))
    out = reports[args.file[0]] if len(args.file) == 1 else {"files": reports}
    if len(pool) > 1:
        frames = {p[0] for p in pool}
        m = measure_sensor_noise_pooled([(f, x) for _, f, x in pool])
        pooled = {"frame": frames.pop() if len(frames) == 1 else "mixed",
                  "std_N": m["std"].tolist(), "lag1": m["lag1"].tolist(),
                  "bias_N": m["bias"].tolist(), "n_samples": m["n_samples"],
                  "segments": m["segments"]}
        print(f"pooled over {len(pool)} files: " + _noise_line(pooled))
        out["pooled_sensor_noise"] = pooled
    if args.json:
        write_json(args.json, out)
    return 0
