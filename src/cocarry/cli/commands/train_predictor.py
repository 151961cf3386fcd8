"""``cocarry train-predictor``: fit a ``direct`` model (also the ``mix`` prior) and save it.

The shipped default (``cocarry/intention/data/direct_default.npz``) was made with
``cocarry train-predictor --simulated --out src/cocarry/intention/data/direct_default.npz``.
"""

from __future__ import annotations

import time

NAME = "train-predictor"
HELP = "train the direct model (and the mix prior) on recordings or simulated humans"
DESCRIPTION = """Fit the direct H-step regression (one model per horizon, shared by x, y, z,
ridge chosen by blocked cross-validation within the training data) and each mix expert's
training error (the mixture's prior), and write them as a .npz model file for
`cocarry predict --method direct|mix --model FILE` and scenarios ([predictor] model = FILE).

--input FILE...: trajectory files with force (same --format / --rate for all).
--simulated: closed-loop simulations of the project's simulated human carrying the bar with
the robot (500 Hz; random minimum-jerk intentions and arm impedances, seeded); what the
predictor sees in the 500 Hz loop (the TCP position and the controller's force)."""


def add_arguments(parser):
    parser.add_argument("--method", default="direct", choices=["direct", "mix"],
                        help="direct or mix (the same model file serves both)")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--input", nargs="+", metavar="FILE", help="training recordings")
    src.add_argument("--simulated", action="store_true",
                     help="train on closed-loop simulations of the simulated human")
    parser.add_argument("--format", default="auto", choices=["auto", "project", "thesis"])
    parser.add_argument("--rate", type=float, default=None,
                        help="sample rate [Hz] (required for thesis recordings)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[5, 10, 20, 25, 50, 100],
                        help="horizons [samples] (default 5 10 20 25 50 100)")
    parser.add_argument("--runs", type=int, default=12,
                        help="--simulated: number of simulated runs (default 12)")
    parser.add_argument("--seed", type=int, default=0, help="--simulated: seed")
    parser.add_argument("--out", required=True, help="model file (.npz)")


def run(args) -> int:
    from ...errors import CocarryError
    from ...intention import fit_direct

    t0 = time.perf_counter()
    if args.simulated:
        from ...system.predictor_data import simulated_recordings

        if args.runs < 1:
            raise CocarryError("--runs: must be >= 1")
        recs, dt, meta = simulated_recordings(args.runs, args.seed, log=print)
        meta["command"] = (f"cocarry train-predictor --simulated --runs {args.runs} "
                           f"--seed {args.seed}")
        model = fit_direct(recs, dt, horizons=args.horizons, meta=meta)
    else:
        from ...trajectories import read_trajectory
        from .predict import train_from_files

        first = read_trajectory(args.input[0], args.format, args.rate)
        if first.n_samples < 2:
            raise CocarryError(f"--input {args.input[0]}: fewer than 2 samples")
        model = train_from_files(args.input, args.format, args.rate, first.dt, args.horizons)
        model.meta["command"] = "cocarry train-predictor --input " + " ".join(args.input)
    path = model.save(args.out)
    print(f"train-predictor: {len(model.horizons)} horizons at dt = {model.dt:g} s, windows "
          f"{model.edges.tolist()} samples, {time.perf_counter() - t0:.1f} s -> {path} "
          f"({path.stat().st_size} bytes)")
    names = ("hold", "cv", "damped", "direct", "cv+direct")
    for h, pr, lam in zip(model.horizons, model.prior, model.ridge, strict=True):
        cells = ", ".join(f"{n} {1e3 * v ** 0.5:.2f}" for n, v in zip(names, pr, strict=True))
        print(f"  H = {h}: ridge {lam:g}; training RMSE [mm] {cells}")
    return 0
