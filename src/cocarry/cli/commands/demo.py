"""``cocarry demo``: the thesis' chapter-6 test in the co-carrying simulation.

Runs ``scenarios/thesis_ch6.toml`` (minimum-jerk trajectory 1, ARX intention predictor with
prediction length 50, variable damping; a simulated human and a UR10e carrying a 1 m, 3 kg bar in
MuJoCo at 500 Hz) and writes a run folder: figures like thesis Figs. 6.1-6.4 plus human force,
intention vs robot, impedance and energy tank; an offscreen-rendered GIF (when a renderer is
available); ``metrics.json``; the per-cycle log ``signals.csv`` (project CSV, readable with
``cocarry.trajectories.read_csv``) and ``signals.npz``. ``--rerun [FILE.rrd]`` also writes a
Rerun recording (default ``recording.rrd`` in the run folder; ``--rerun-spawn`` streams it to a
viewer). ``--set table.key=value`` (repeatable) changes a scenario key for this run, e.g.
``--set admittance.damping=10 --set predictor.name=cv``; ``run.json`` records them as
``"overrides"`` (the folder is ``runs/demo`` with or without them: ``--out`` keeps runs apart).
"""

from __future__ import annotations

import os

# offscreen rendering for the animation; must be set before MuJoCo is first imported
os.environ.setdefault("MUJOCO_GL", "egl")

import time

NAME = "demo"
HELP = "run the thesis' chapter-6 co-carrying test in simulation and write a run folder"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--out", default="runs/demo",
                        help="run folder (default: runs/demo); a reused folder's previous run "
                        "files are removed first, run.json says whether the run completed")
    parser.add_argument("--scenario", default="thesis-ch6",
                        help="shipped scenario name or TOML file (default: thesis-ch6)")
    from ...system.cli_support import add_set_argument

    add_set_argument(parser)
    parser.add_argument("--no-animation", action="store_true", help="skip the GIF")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    from ...system.rerun_log import add_rerun_arguments

    add_rerun_arguments(parser)


def run(args) -> int:
    from ...system import run_scenario, write_run
    from ...system.cli_support import (
        apply_set,
        progress_bar,
        record_overrides,
        resolve_scenario,
        summary_lines,
    )
    from ...system.rerun_log import record_run, target_from_args
    from ...system.runner import prepare, run_folder

    t0 = time.perf_counter()
    rerun = target_from_args(args, default=f"{args.out}/recording.rrd")
    scen = apply_set(resolve_scenario(args.scenario), args)
    tr = scen["trajectory"]
    path = tr["preset"] if tr["waypoints"] is None else "waypoints"
    print(f"demo: {scen.name} — {path}, "
          f"predictor {scen['predictor']['name']} (H = {scen['predictor']['horizon']}), "
          f"estimator {scen['estimator']['name']}, {scen['object']['kind']} "
          f"{scen['object']['length']:g} m / {scen['object']['mass']:g} kg, "
          f"{scen.duration:.1f} s")
    with run_folder(args.out) as folder:   # checks the folder now, run.json written last
        record_overrides(folder, args)
        prepare(scen, log=print)
        cb, close = progress_bar("simulating", not args.quiet)
        try:
            result = run_scenario(scen, progress=cb)
        finally:
            close()
        print("writing figures, log and animation ...")
        out = write_run(result, folder, animation=not args.no_animation, log=print)
        record_run(rerun, result.log, scen, name=scen.name, folder=folder)
    for line in summary_lines(result, out):
        print(line)
    print(f"demo: done in {time.perf_counter() - t0:.1f} s")
    return 0
