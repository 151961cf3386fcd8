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
Errors are truth - prediction, in metres. Horizons are in samples.
direct / mix are trained models: --train FILE... fits one on those recordings (same --format
and --rate as --input), --model FILE loads one (cocarry train-predictor); without either the
shipped default (500 Hz, simulated humans) is used.
--predictions FILE (online protocol): a CSV "sample,target,x,y,z", one row per prediction:
the prediction made with rows 0..sample of the input for row target = sample + H."""


def add_arguments(parser):
    from ...intention import METHODS

    parser.add_argument("--input", required=True, help="trajectory file (project CSV or thesis)")
    parser.add_argument("--format", default="auto", choices=["auto", "project", "thesis"],
                        help="file format (default: by header)")
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate [Hz] (required for thesis recordings)")
    parser.add_argument("--method", required=True,
                        help=f"{', '.join(METHODS)}, or your own predictor: module:attribute "
                             "or an installed entry point of cocarry.predictors (docs/api.md; "
                             "online protocol)")
    parser.add_argument("--horizon", type=int, required=True,
                        help="samples ahead (online) or prediction length L (thesis)")
    parser.add_argument("--protocol", default="online",
                        choices=["online", "thesis", "thesis-literal"])
    parser.add_argument("--min-p", type=int, default=None,
                        help="thesis protocol: start samples (default: = horizon)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="predictor setting, e.g. --set lam=0.99 (repeatable)")
    parser.add_argument("--train", nargs="+", default=None, metavar="FILE",
                        help="direct/mix: train the model on these recordings (same --format "
                             "and --rate as --input)")
    parser.add_argument("--model", default=None,
                        help="direct/mix: a model file from cocarry train-predictor")
    parser.add_argument("--predictions", default=None,
                        help="online protocol: write every prediction as CSV "
                             "(sample,target,x,y,z) here")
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
        METHODS,
        NAMES,
        batch_model,
        make_predictor,
        online_protocol,
        predictor_names,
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
    own = [n for n in predictor_names() if n not in NAMES]   # registered / entry points
    if args.method not in METHODS and args.method not in own and ":" not in args.method:
        raise CocarryError(f"--method: expected one of {', '.join(METHODS + tuple(own))} or "
                           f"module:attribute (your own predictor), got {args.method!r}")
    settings = _settings(args.set, args.method, args.protocol)
    dt = traj.dt if traj.n_samples > 1 else 0.002
    if args.predictions and args.protocol != "online":
        raise CocarryError("--predictions: only under --protocol online")
    settings.update(_trained_model(args, dt))
    weights = None
    if args.protocol == "online":
        pred = make_predictor(args.method, args.horizon, dt=dt, **settings)
        res = online_protocol(pred, traj.position, traj.force)
        t_pred = traj.t[args.horizon:]
        shown = res["prediction"][:-args.horizon]
        truth = res["target"]
        if args.predictions:
            write_predictions(args.predictions, res["prediction"], args.horizon)
        if args.method == "mix":
            _, weights = pred.run(traj.position, traj.force)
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
        _plot(t_pred, truth, shown, args, traj, weights)
    rm = "  ".join(f"{ax}: rmse {1e3 * axes[ax]['rmse']:.3f} mm" for ax in "xyz")
    print(f"{args.method} ({args.protocol}, H/L = {args.horizon}): {rm}; "
          f"{payload['us_per_sample']:.1f} us/sample")
    return 0


def _trained_model(args, dt) -> dict:
    """``{"model": …}`` from ``--train`` / ``--model`` (direct, mix), else ``{}``."""
    from ...errors import CocarryError

    if args.train is None and args.model is None:
        return {}
    if args.method not in ("direct", "mix"):
        raise CocarryError(f"--train/--model: only for direct and mix, not {args.method}")
    if args.train is not None and args.model is not None:
        raise CocarryError("--train and --model: give one of them")
    if args.model is not None:
        from ...intention import load_direct

        return {"model": load_direct(args.model)}
    return {"model": train_from_files(args.train, args.format, args.rate, dt, [args.horizon])}


def train_from_files(files, fmt, rate, dt, horizons, **fit):
    """A :class:`~cocarry.intention.DirectModel` fitted on trajectory ``files`` (read with
    ``fmt`` / ``rate``); every file must have force columns and the sample time ``dt``."""
    import math

    from ...errors import CocarryError
    from ...intention import fit_direct
    from ...trajectories import read_trajectory

    recs = []
    for f in files:
        tr = read_trajectory(f, fmt, rate)
        if tr.force is None:
            raise CocarryError(f"--train {f}: has no force columns (fx, fy, fz)")
        if tr.n_samples < 2 or not math.isclose(tr.dt, dt, rel_tol=1e-6):
            raise CocarryError(f"--train {f}: sample time {tr.dt if tr.n_samples > 1 else 0:g}"
                               f" s differs from the input's {dt:g} s")
        recs.append((tr.position, tr.force))
    meta = {"command": "cocarry predict --train", "files": [str(f) for f in files]}
    return fit_direct(recs, dt, horizons=horizons, meta=meta, **fit)


def write_predictions(path, prediction, horizon: int):
    """CSV ``sample,target,x,y,z``: row ``k`` of ``prediction`` (made with samples ``0..k``)
    for ``target = k + horizon`` (targets past the end are included: every prediction made)."""
    from pathlib import Path

    import numpy as np

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = np.arange(len(prediction))
    table = np.column_stack([k, k + horizon, prediction])
    np.savetxt(path, table, delimiter=",", header="sample,target,x,y,z", comments="",
               fmt=["%d", "%d", "%.9g", "%.9g", "%.9g"])
    return path


def _plot(t, truth, pred, args, traj, weights=None):
    import matplotlib.pyplot as plt

    from ...plotting import AXIS_COLORS, save

    if weights is not None:
        from ...intention.direct import EXPERTS

        fig, axs = plt.subplots(4, 2, figsize=(11, 9), sharex=True)
        gs = axs[3, 0].get_gridspec()
        for a in axs[3]:
            a.remove()
        wax = fig.add_subplot(gs[3, :])
        for e, name in enumerate(EXPERTS):
            wax.plot(traj.t, weights[:, e], lw=1.0, label=name)
        wax.set_ylabel("mix weight")
        wax.set_xlabel("time [s]")
        wax.set_ylim(-0.02, 1.02)
        wax.legend(fontsize=8, ncol=len(EXPERTS))
        wax.grid(alpha=0.3)
    else:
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
    axs[2, 0].set_xlabel("time [s]")
    axs[2, 1].set_xlabel("time [s]")
    fig.suptitle(f"{args.method}, {args.protocol} protocol, H/L = {args.horizon} samples "
                 f"({traj.meta.get('source', args.input)})")
    fig.tight_layout()
    save(fig, args.plot)
