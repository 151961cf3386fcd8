"""``cocarry demo``: the main demonstration.

Until the full co-carrying simulation exists this generates the thesis' four minimum-jerk
trajectories (Table 3.1), writes them as project CSV files and plots them like thesis Fig. 3.2.
"""

from __future__ import annotations

import time
from pathlib import Path

NAME = "demo"
HELP = "run the main demo and write its figures and data to a run folder"


def add_arguments(parser):
    parser.add_argument("--out", default="runs/demo", help="run folder (default: runs/demo)")


def run(args) -> int:
    from ...plotting import plot_trajectory
    from ...trajectories import preset_names, thesis_trajectory

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for name in preset_names():
        traj = thesis_trajectory(name, mass=1.0)
        traj.to_csv(out / f"{name}.csv")
        plot_trajectory(traj, out / f"{name}.png", title=f"{name} (thesis Table 3.1), F = 1 kg · a")
        print(f"  {name}: {traj.n_samples} samples, {traj.duration:.1f} s")
    print(f"demo: wrote {out}/mjt1..4.csv and .png in {time.perf_counter() - t0:.1f} s")
    return 0
