"""``cocarry simulate --scenario FILE``: run any scenario like the demo.

Writes the same run folder as ``cocarry demo`` (figures, ``metrics.json``, ``signals.csv`` /
``signals.npz``; the animation only with ``--animation``) and optionally a copy of the metrics to
``--json``; ``--rerun [FILE.rrd]`` also writes a Rerun recording of the scene and every signal
(default ``recording.rrd`` in the run folder; ``--rerun-spawn`` streams it to a viewer). The
scenario keys are documented in ``docs/system.md``.
"""

from __future__ import annotations

import os

# offscreen rendering for the animation; must be set before MuJoCo is first imported
os.environ.setdefault("MUJOCO_GL", "egl")

NAME = "simulate"
HELP = "run a co-carrying scenario (TOML) in simulation and write its run folder"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--scenario", required=True,
                        help="scenario TOML file (or the name of a shipped scenario)")
    parser.add_argument("--out", default=None, help="run folder (default: runs/<scenario name>)")
    parser.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    parser.add_argument("--animation", action="store_true", help="render an animation GIF")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-csv", action="store_true", help="skip signals.csv (npz only)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    from ...system.rerun_log import add_rerun_arguments

    add_rerun_arguments(parser)


def run(args) -> int:
    from ...system import run_scenario, write_run
    from ...system.cli_support import progress_bar, resolve_scenario, summary_lines
    from ...system.rerun_log import record_run, target_from_args
    from ...system.runner import prepare
    from .._common import write_json

    scen = resolve_scenario(args.scenario)
    out = args.out or f"runs/{scen.name}"
    rerun = target_from_args(args, default=f"{out}/recording.rrd")
    prepare(scen, log=print)
    cb, close = progress_bar(f"simulating {scen.name}", not args.quiet)
    try:
        result = run_scenario(scen, progress=cb)
    finally:
        close()
    folder = write_run(result, out, plots=not args.no_plots, csv=not args.no_csv,
                       animation=args.animation, log=print)
    record_run(rerun, result.log, scen, name=scen.name)
    if args.json:
        write_json(args.json, result.metrics)
    for line in summary_lines(result, folder):
        print(line)
    return 0 if result.metrics["stable"] else 1
