"""``cocarry predict``: run a motion-intention predictor over a recorded trajectory."""

from __future__ import annotations

NAME = "predict"
HELP = "predict the position H samples ahead from position and force (ARX, NARX, SBL, ...)"
DESCRIPTION = """Run one predictor over a trajectory file and report its errors.

--protocol online (default): at every sample t predict x(t+H) from data up to t.
--protocol thesis: thesis Algorithm 1 with L = --horizon (refit every L samples, forecast the
next L from their forces; no measured position after the first --min-p samples); for
arx-thesis, arx and narx.
--protocol thesis-literal: Algorithm 1's loop exactly as printed in the thesis (the start
forces are reused for the first forecast and one force per block is dropped); with arx-thesis
this reproduces the thesis' Tables 3.2-3.4.
Errors are truth - prediction, in metres. Horizons are in samples."""


def add_arguments(parser):
    from ...intention import METHODS

    parser.add_argument("--input", required=True, help="trajectory file (project CSV or thesis)")
    parser.add_argument("--format", default="auto", choices=["auto", "project", "thesis"],
                        help="file format (default: by header)")
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate [Hz] (required for thesis recordings)")
    parser.add_argument("--method", required=True, choices=list(METHODS))
    parser.add_argument("--horizon", type=int, required=True,
                        help="samples ahead (online) or prediction length L (thesis)")
    parser.add_argument("--protocol", default="online",
                        choices=["online", "thesis", "thesis-literal"])
    parser.add_argument("--min-p", type=int, default=None,
                        help="thesis protocol: start samples (default: = horizon)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="predictor setting, e.g. --set lam=0.99 (repeatable)")
    parser.add_argument("--json", default=None, help="write the result as JSON here")
    parser.add_argument("--plot", default=None, help="write a PNG like thesis Fig. 3.6 here")


_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}
_KIND = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _convert(key: str, text: str, hint):
    """``text`` converted to the type ``hint`` of setting ``key`` (see
    :func:`cocarry.intention.setting_types`); a one-line CocarryError names the key otherwise."""
    from ...errors import CocarryError

    options = hint if isinstance(hint, tuple) else (hint,)
    if type(None) in options and text.strip().lower() == "none":
        return None
    for opt in options:
        if opt is None or opt is str:  # unannotated (e.g. a model path) or a string
            return text
        if opt is bool:
            low = text.strip().lower()
            if low in _TRUE or low in _FALSE:
                return low in _TRUE
        elif opt is int:
            try:
                return int(text)
            except ValueError:
                pass
        elif opt is float:
            try:
                return float(text)
            except ValueError:
                pass
    kinds = [_KIND[o] for o in options if o in _KIND]
    if not kinds:
        raise CocarryError(f"--set {key}: cannot be set from the command line")
    if type(None) in options:
        kinds.append("none")
    raise CocarryError(f"--set {key}: expected {' or '.join(kinds)}, got {text!r}")


def _settings(items, method: str, protocol: str = "online") -> dict:
    """Parse ``--set KEY=VALUE`` items by the type of the method's parameter ``KEY``."""
    from ...errors import CocarryError
    from ...intention import setting_types

    known = setting_types(method, protocol)
    out = {}
    for item in items:
        if "=" not in item:
            raise CocarryError(f"--set: expected KEY=VALUE, got {item!r}")
        key, val = (part.strip() for part in item.split("=", 1))
        if key not in known:
            raise CocarryError(f"--set {key}: unknown setting for {method} ({protocol} protocol);"
                               f" choose from {', '.join(known) or 'none'}")
        out[key] = _convert(key, val, known[key][0])
    return out


def run(args) -> int:
    import numpy as np

    from ...errors import CocarryError
    from ...intention import (
        batch_model,
        make_predictor,
        online_protocol,
        thesis_protocol,
        thesis_protocol_literal,
    )
    from ...outputs import check_writable
    from ...trajectories import read_trajectory
    from .._common import write_json

    for out in (args.json, args.plot):
        if out:
            check_writable(out)
    traj = read_trajectory(args.input, args.format, args.rate)
    if traj.force is None:
        raise CocarryError(f"{args.input}: has no force columns (fx, fy, fz)")
    settings = _settings(args.set, args.method, args.protocol)
    dt = traj.dt if traj.n_samples > 1 else 0.002
    if args.protocol == "online":
        pred = make_predictor(args.method, args.horizon, dt=dt, **settings)
        res = online_protocol(pred, traj.position, traj.force)
        t_pred = traj.t[args.horizon:]
        shown = res["prediction"][:-args.horizon]
        truth = res["target"]
    else:
        model = batch_model(args.method, **settings)
        proto = thesis_protocol if args.protocol == "thesis" else thesis_protocol_literal
        with np.errstate(all="ignore"):  # a diverging model is reported, not warned about
            res = proto(model, traj.position, traj.force, args.horizon, args.min_p)
        start, stop = res["start"], len(res["prediction"])
        t_pred = traj.t[start:stop]
        shown = res["prediction"][start:]
        truth = traj.position[start:stop]
    axes = {ax: {k: res["stats"][ax][k] for k in ("max_abs_error", "end_error", "mean_error",
                                                  "rmse")} for ax in "xyz"}
    payload = {"method": args.method, "protocol": args.protocol, "horizon": args.horizon,
               "n_samples": int(traj.n_samples), "axes": axes,
               "us_per_sample": float(res["us_per_sample"])}
    if args.protocol != "online":
        payload["min_p"] = int(res["min_p"])
        payload["diverged"] = bool(res["diverged"])
        payload["diverged_axes"] = list(res["diverged_axes"])
    else:  # a prediction that overflowed: its errors are written as null (strict JSON)
        bad = [ax for ax in "xyz" if not np.all(np.isfinite(list(axes[ax].values())))]
        payload["diverged"] = bool(bad)
        payload["diverged_axes"] = bad
    if args.json:
        write_json(args.json, payload)
    if args.plot:
        _plot(t_pred, truth, shown, args, traj)
    rm = "  ".join(f"{ax}: rmse {1e3 * axes[ax]['rmse']:.3f} mm" for ax in "xyz")
    print(f"{args.method} ({args.protocol}, H/L = {args.horizon}): {rm}; "
          f"{payload['us_per_sample']:.1f} us/sample")
    return 0


def _plot(t, truth, pred, args, traj):
    import matplotlib.pyplot as plt

    from ...plotting import AXIS_COLORS, save

    fig, axs = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for i, ax in enumerate("xyz"):
        axs[i, 0].plot(t, truth[:, i], color="k", lw=1.2, label="ground truth")
        axs[i, 0].plot(t, pred[:, i], color=AXIS_COLORS[i], lw=1.0, ls="--", label="prediction")
        axs[i, 0].set_ylabel(f"{ax} [m]")
        axs[i, 1].plot(t, truth[:, i] - pred[:, i], color=AXIS_COLORS[i], lw=1.0)
        axs[i, 1].set_ylabel(f"error {ax} [m]")
        for a in axs[i]:
            a.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[-1, 0].set_xlabel("time [s]")
    axs[-1, 1].set_xlabel("time [s]")
    fig.suptitle(f"{args.method}, {args.protocol} protocol, H/L = {args.horizon} samples "
                 f"({traj.meta.get('source', args.input)})")
    fig.tight_layout()
    save(fig, args.plot)
