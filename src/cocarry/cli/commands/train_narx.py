"""``cocarry train-narx``: (re)train the NARX network on the thesis data set (§3.2).

The shipped default model (``cocarry/intention/data/narx_default.npz``) was made with the
defaults of this command: ``cocarry train-narx --out src/cocarry/intention/data/narx_default.npz``.
"""

from __future__ import annotations

import time

NAME = "train-narx"
HELP = "train the NARX network (narxnet(1:2,1:2,10)-equivalent, Levenberg-Marquardt)"
DESCRIPTION = """Train the per-axis NARX network open loop (series-parallel) with
Levenberg-Marquardt on excerpts of the thesis' random minimum-jerk data set (5 kg), with
force-noise augmentation and rest segments, then check it closed loop on
mjt1-4 (5 kg). Seeded and reproducible."""


def add_arguments(parser):
    parser.add_argument("--out", default="runs/narx/narx.npz", help="model file (.npz)")
    parser.add_argument("--trajectories", type=int, default=150,
                        help="random trajectories drawn from the data set (default 150; the "
                             "thesis used 1000 — excerpts of a subset train in about a minute)")
    parser.add_argument("--window", type=int, default=400,
                        help="samples per excerpt and axis (default 400)")
    parser.add_argument("--epochs", type=int, default=150, help="maximum LM epochs (default 150)")
    parser.add_argument("--hidden", type=int, default=10, help="hidden tanh units (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of data and initialisation")
    parser.add_argument("--no-noise", action="store_true", help="disable force-noise augmentation")
    parser.add_argument("--rest-fraction", type=float, default=0.2,
                        help="rest blocks as a fraction of motion blocks (default 0.2)")


def run(args) -> int:
    import numpy as np

    from ...errors import CocarryError
    from ...intention.narx import train_narx, training_blocks
    from ...intention.protocols import error_stats
    from ...trajectories import preset_names, thesis_trajectory

    for name in ("trajectories", "window", "epochs", "hidden"):
        if getattr(args, name) < (5 if name == "window" else 1):
            raise CocarryError(f"--{name}: must be a positive integer")
    if not 0 <= args.rest_fraction <= 5:
        raise CocarryError("--rest-fraction: must be in [0, 5]")
    from ...outputs import check_writable

    if not str(args.out).endswith(".npz"):
        raise CocarryError(f"--out: model file must end in .npz, got {args.out!r}")
    check_writable(args.out)
    t0 = time.perf_counter()
    blocks = training_blocks(n_traj=args.trajectories, seed=args.seed, window=args.window,
                             rest_fraction=args.rest_fraction, noise=not args.no_noise)
    meta = {"command": "cocarry train-narx", "trajectories": args.trajectories,
            "window": args.window, "noise": not args.no_noise,
            "rest_fraction": args.rest_fraction, "mass_kg": 5.0,
            "data": "generate_dataset(n, seed) (thesis §3.2)"}
    net = train_narx(blocks, hidden=args.hidden, epochs=args.epochs, seed=args.seed,
                     progress=True, meta=meta)
    path = net.save(args.out)
    print(f"train-narx: {net.n_params} parameters, stop={net.meta['stop']} after "
          f"{net.meta['epochs_run']} epochs, {time.perf_counter() - t0:.1f} s -> {path} "
          f"({path.stat().st_size} bytes)")
    for name in preset_names():
        tr = thesis_trajectory(name, mass=5.0)
        y = net.simulate(tr.force, tr.position[0])
        st = error_stats(tr.position - y)
        rm = ", ".join(f"{ax} {1e3 * st[ax]['rmse']:.3f}" for ax in "xyz")
        print(f"  closed loop {name} (5 kg): RMSE [mm] {rm}")
    _ = np
    return 0
