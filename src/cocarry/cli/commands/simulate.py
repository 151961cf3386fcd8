"""``cocarry simulate --scenario FILE``: run any scenario like the demo.

Writes the same run folder as ``cocarry demo`` (figures, ``metrics.json``, ``signals.csv`` /
``signals.npz``; the animation only with ``--animation``) and optionally a copy of the metrics to
``--json``; ``--rerun [FILE.rrd]`` also writes a Rerun recording of the scene and every signal
(default ``recording.rrd`` in the run folder; ``--rerun-spawn`` streams it to a viewer). The
scenario keys are documented in ``docs/system.md``; ``--set table.key=value`` (repeatable)
changes one of them for this run, e.g. ``--set human.stiffness=1200 --set predictor.name=none``
(``run.json`` records them as ``"overrides"``; the default folder ``runs/<name>`` is the same
with or without them, so give ``--out`` or ``--set name=NAME`` to keep runs apart).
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
    from ...system.cli_support import add_set_argument

    add_set_argument(parser)
    parser.add_argument("--out", default=None,
                        help="run folder (default: runs/<scenario name>, the same with or "
                        "without --set: give --out or --set name=NAME to keep runs apart); a "
                        "reused folder's previous run files are removed first, run.json says "
                        "whether the run completed and records the --set overrides")
    parser.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    parser.add_argument("--animation", action="store_true", help="render an animation GIF")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-csv", action="store_true", help="skip signals.csv (npz only)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    rec = parser.add_argument_group(
        "recorded path", "replace the scenario's intended path by a recording (the keys of "
        "[trajectory]: recording, format, rate, trim, scale; docs/real_paths.md)")
    rec.add_argument("--recording", default=None, metavar="FILE",
                     help="a recorded hand/TCP path (CSV) as the human's intended motion")
    rec.add_argument("--format", default=None, choices=("auto", "project", "thesis"),
                     help="the recording's format (default: by header)")
    rec.add_argument("--rate", type=float, default=None,
                     help="sample rate [Hz] of a recording without timestamps (thesis: 50)")
    rec.add_argument("--trim", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                     help="keep the recording's samples from T0 to T1 s")
    rec.add_argument("--scale", type=float, default=None,
                     help="scale of the recorded path about its first sample")
    from ...system.rerun_log import add_rerun_arguments

    add_rerun_arguments(parser)


def run(args) -> int:
    from ...outputs import check_writable
    from ...system import run_scenario, write_run
    from ...system.cli_support import (
        apply_set,
        progress_bar,
        record_overrides,
        resolve_scenario,
        summary_lines,
        with_recording,
    )
    from ...system.rerun_log import record_run, target_from_args
    from ...system.runner import prepare, run_folder
    from .._common import write_json

    scen = resolve_scenario(args.scenario)
    scen = apply_set(with_recording(scen, args), args)
    out = args.out or f"runs/{scen.name}"
    rerun = target_from_args(args, default=f"{out}/recording.rrd")
    if args.json:
        check_writable(args.json)
    with run_folder(out) as folder:     # checks the folder now, run.json written last
        record_overrides(folder, args)
        prepare(scen, log=print)
        cb, close = progress_bar(f"simulating {scen.name}", not args.quiet)
        try:
            result = run_scenario(scen, progress=cb)
        finally:
            close()
        write_run(result, folder, plots=not args.no_plots, csv=not args.no_csv,
                  animation=args.animation, log=print)
        record_run(rerun, result.log, scen, name=scen.name, folder=folder)
        if args.json:
            write_json(args.json, result.metrics)
    for line in summary_lines(result, folder.path):
        print(line)
    return 0 if result.metrics["stable"] else 1
