"""``cocarry estimate``: estimate the human's impedance from a recorded CSV.

The input is a project CSV with at least ``t,x,y,z,fx,fy,fz`` (or a thesis recording with
``--rate``); positions are differentiated by the estimators themselves. Writes a JSON with
``method`` and ``axes`` → ``x``/``y``/``z`` → ``mass``, ``damping``, ``stiffness`` (null where
the method does not estimate one, or — ``online``/``iefd`` — where the data do not determine it:
then ``undetermined`` gives the reason, with the probe band found in the data in
``excited_band_hz``) and ``*_std`` when the method gives one; ``--plot`` draws the estimates over
time.
"""

from __future__ import annotations

import numpy as np

NAME = "estimate"
HELP = "estimate human mass, damping and stiffness from position + force data"


def add_arguments(parser):
    from ...impedance import METHODS

    parser.add_argument("--input", required=True, help="CSV file (t,x,y,z,fx,fy,fz ...)")
    parser.add_argument("--method", required=True, choices=METHODS)
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate [Hz] (required for thesis recordings)")
    parser.add_argument("--format", default="auto", choices=("auto", "project", "thesis"))
    parser.add_argument("--json", required=True, help="output JSON path")
    parser.add_argument("--plot", default=None, help="PNG of the estimates over time")


def run(args) -> int:
    from ...impedance import estimate
    from ...outputs import check_writable
    from ...trajectories import read_trajectory
    from .._common import write_json

    for out in (args.json, args.plot):
        if out:
            check_writable(out)
    traj = read_trajectory(args.input, fmt=args.format, rate=args.rate)
    track = estimate(traj, args.method)
    final = track.final
    payload = {"method": args.method, "input": str(args.input), "n_samples": traj.n_samples,
               "rate_hz": traj.rate, "axes": final.as_dict()}
    if "changes_detected" in track.info:
        payload["changes_detected"] = track.info["changes_detected"]
    if args.method == "variable-damping":
        payload["damping_lower_bound"] = track.info["damping_lower_bound"]
        payload["p_max"], payload["p_min"] = track.info["p_max"], track.info["p_min"]
    if "fits" in track.info:
        payload["coherence"] = {ax: (None if ft is None else ft.coherence)
                                for ax, ft in zip("xyz", track.info["fits"], strict=True)}
    if "undetermined" in track.info:
        # parameters refused (null) because the data do not determine them, with the reason
        payload["undetermined"] = track.info["undetermined"]
        payload["excited_band_hz"] = track.info["excited_band"]
    payload["warnings"] = track.info.get("warnings", [])
    write_json(args.json, payload)
    print(f"{args.method}: wrote {args.json}")
    for w in payload["warnings"]:
        print(f"  warning: {w}")
    for ax, d in payload["axes"].items():
        vals = ", ".join(f"{k}={v:.4g}" for k, v in d.items() if v is not None
                         and not k.endswith("_std"))
        print(f"  {ax}: {vals or 'not estimated'}")
    if args.plot:
        _plot(track, args.plot, args.method)
        print(f"  plot: {args.plot}")
    return 0


def _plot(track, path, method):
    from ...plotting import AXIS_COLORS, plt, save

    names = [n for n in ("stiffness", "damping", "mass") if getattr(track, n) is not None]
    units = {"stiffness": "N/m", "damping": "N·s/m", "mass": "kg"}
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(9, 2.4 * len(names) + 0.5))
    for ax, n in zip(np.atleast_1d(axes), names, strict=True):
        val = getattr(track, n)
        std = getattr(track, n + "_std")
        for j in range(3):
            ax.plot(track.t, val[:, j], color=AXIS_COLORS[j], lw=1.2, label="xyz"[j])
            if std is not None:
                ax.fill_between(track.t, val[:, j] - std[:, j], val[:, j] + std[:, j],
                                color=AXIS_COLORS[j], alpha=0.15, lw=0)
        ax.set_ylabel(f"{n} [{units[n]}]")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(ncol=3, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(f"cocarry estimate --method {method}")
    save(fig, path)
