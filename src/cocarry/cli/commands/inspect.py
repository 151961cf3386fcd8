"""``cocarry inspect``: facts about a recording (rate, speeds, sensor noise, frames)."""

from __future__ import annotations

NAME = "inspect"
HELP = "report a recording's implied speeds per sample rate, sensor noise/bias and frame check"
DESCRIPTION = """\
Print what a recording says about itself: its length, the hand speeds and movement durations it
implies at candidate sample rates (the thesis recorder stored no timestamps), the force sensor's
noise and bias over the untouched resting segments, and the correlation of force with velocity in
the TCP frame (as recorded) and in the base frame (after conversion).

example:
  cocarry inspect ../shared/data/thesis/physical_traj_1.csv --format thesis
"""

CANDIDATE_RATES = (500.0, 125.0, 100.0, 50.0, 25.0)


def add_arguments(parser):
    parser.add_argument("file", help="trajectory file")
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
        corr = lambda f: [float(np.corrcoef(f[:, i], v[:, i])[0, 1]) for i in range(3)]  # noqa: E731
        report["force_velocity_correlation"] = {"base": corr(traj.force)}
        if f_raw is not None:
            report["force_velocity_correlation"]["tcp"] = corr(f_raw)
    return report


def run(args) -> int:
    from ...trajectories import read_trajectory
    from .._common import write_json

    fmt_rate = args.rate if args.rate is not None else 500.0
    traj = read_trajectory(args.file, args.format,
                           fmt_rate if args.format != "project" else args.rate)
    rates = (args.rate,) if args.rate else CANDIDATE_RATES
    rep = inspect_trajectory(traj, rates)
    print(f"{args.file}: {rep['n_samples']} samples, path {rep['path_length_m']:.3f} m, "
          f"median step while moving {rep['step_median_m'] * 1e3:.2f} mm/sample")
    for rate, r in rep["rates"].items():
        print(f"  at {rate:>4} Hz: duration {r['duration_s']:6.1f} s, median speed "
              f"{r['median_moving_speed_mps']:.3f} m/s, peak {r['peak_speed_mps']:.2f} m/s")
    noise = rep.get("sensor_noise")
    if noise and "std_N" in noise:
        fmt = lambda xs: "/".join(f"{x:.2f}" for x in xs)  # noqa: E731
        print(f"  sensor noise at rest ({noise['frame']} frame, {noise['n_samples']} samples): "
              f"std {fmt(noise['std_N'])} N, lag-1 corr {fmt(noise['lag1'])}, bias "
              + "; ".join(fmt(b) for b in noise["bias_N"]) + " N")
    elif noise:
        print(f"  sensor noise: {noise['error']}")
    if "force_velocity_correlation" in rep:
        for frame, c in rep["force_velocity_correlation"].items():
            print(f"  corr(force, velocity) per axis, {frame} frame: "
                  + ", ".join(f"{x:+.2f}" for x in c))
    if args.json:
        write_json(args.json, rep)
    return 0
