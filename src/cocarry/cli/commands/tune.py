"""``cocarry tune --spec study.toml --params KEY,KEY --trials N --out DIR``: settings that do best
across a population.

Optuna's TPE (seeded with ``--seed``, default the study's seed) proposes values of the chosen
``[tune.params]`` of the study file; each trial runs the study (``[tune] n`` samples, the same
samples every trial) and scores ``[tune] statistic`` of ``[tune] metric`` subject to
``[tune.constraints]`` (``docs/study.md``). Writes ``DIR/optuna.db`` (SQLite: running the command
again resumes the study; ``optuna-dashboard sqlite:///DIR/optuna.db`` shows it), ``DIR/tune.json``
and the best settings as a scenario, ``DIR/best.toml`` (``cocarry simulate --scenario
DIR/best.toml`` runs it). Needs ``pip install -e '.[tune]'``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

NAME = "tune"
HELP = "tune scenario keys with Optuna against a study's population metric"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--spec", required=True, help="study TOML file with a [tune] table")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--params", default=None,
                        help="comma-separated keys of [tune.params] to tune (default: all)")
    parser.add_argument("--trials", type=int, default=None,
                        help="number of trials (default: [tune] trials)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of the TPE sampler (default: the study's seed)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes per trial (default: all cores)")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="run each trial's runs as Ray tasks (local, or the cluster at "
                        "ADDRESS)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from ...errors import CocarryError
    from ...system.study import load_study
    from ...system.tune import tune

    spec = load_study(args.spec)
    params = None
    if args.params:
        params = [p.strip() for p in args.params.split(",") if p.strip()]
        if not params:
            raise CocarryError("--params: empty")
    if args.trials is not None and args.trials < 1:
        raise CocarryError(f"--trials: must be >= 1, got {args.trials}")
    rep = tune(spec, args.out, params=params, trials=args.trials, seed=args.seed,
               workers=args.workers, ray=args.ray is not None, ray_address=args.ray or None,
               progress=not args.quiet, log=print)
    return 0 if rep["best_feasible"] else 1
