"""``cocarry plot``: draw a trajectory file like thesis Figure 3.2."""

from __future__ import annotations

NAME = "plot"
HELP = "plot position, velocity, acceleration (and force) of a trajectory file per axis"
DESCRIPTION = """\
Draw position, velocity and acceleration (and force when present) per axis against time, like
thesis Figure 3.2. Reads the project CSV, or a thesis recording with --format thesis --rate HZ
(velocity/acceleration are then differentiated from the position; force in the base frame).

example:
  cocarry plot mjt1.csv --out mjt1.png
"""


def add_arguments(parser):
    parser.add_argument("file", help="trajectory file (project CSV or thesis recording)")
    parser.add_argument("--out", required=True, help="output image (.png, .pdf, .svg)")
    parser.add_argument("--format", choices=("auto", "project", "thesis"), default="auto",
                        help="input format (default: detect from the header)")
    parser.add_argument("--rate", type=float, help="sample rate [Hz] (needed for thesis files)")
    parser.add_argument("--title", help="figure title (default: the file name)")


def run(args) -> int:
    from pathlib import Path

    from ...plotting import plot_trajectory
    from ...trajectories import read_trajectory

    traj = read_trajectory(args.file, args.format, args.rate)
    out = plot_trajectory(traj, args.out, title=args.title or Path(args.file).name)
    print(f"wrote {out}")
    return 0
