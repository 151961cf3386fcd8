"""``cocarry dataset``: random minimum-jerk training set (thesis §3.2)."""

from __future__ import annotations

NAME = "dataset"
HELP = "generate a seeded random minimum-jerk training set (thesis §3.2) as .npz"
DESCRIPTION = """\
Generate N random minimum-jerk trajectories as in the thesis (2-5 waypoints, coordinates uniform
in [-0.5, 0.5] m, integer time gaps of 1-7 s, zero boundary velocity and acceleration), seeded and
reproducible, and save them in a self-describing .npz with the generation parameters. Load with
cocarry.trajectories.load_dataset(path).

example:
  cocarry dataset --n 1000 --seed 0 --out train.npz
"""


def add_arguments(parser):
    parser.add_argument("--n", type=int, default=1000, help="number of trajectories (1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (0)")
    parser.add_argument("--mass", type=float, default=5.0, help="mass for F = m a [kg] (5)")
    parser.add_argument("--rate", type=float, default=500.0, help="sample rate [Hz] (500)")
    parser.add_argument("--with-samples", action="store_true",
                        help="also store all samples (float32; large) for other tools")
    parser.add_argument("--out", required=True, help="output .npz file")


def run(args) -> int:
    import time

    from ...errors import CocarryError
    from ...outputs import check_writable
    from ...trajectories import generate_dataset

    if not args.out.endswith(".npz"):
        raise CocarryError(f"--out: dataset file must end in .npz, got {args.out!r}")
    check_writable(args.out)
    t0 = time.perf_counter()
    ds = generate_dataset(args.n, args.seed, rate=args.rate, mass=args.mass, progress=True)
    path = ds.save(args.out, with_samples=args.with_samples)
    print(f"wrote {path}: {len(ds)} trajectories, {ds.n_samples} samples at {ds.rate:g} Hz, "
          f"in {time.perf_counter() - t0:.2f} s")
    return 0
