"""``cocarry study --spec study.toml --out DIR``: one controller across a sampled population.

Runs every sample of the study file (``docs/study.md``) through the same simulation as
``cocarry simulate`` and writes ``DIR/results.csv`` (one row per run, appended as runs finish),
``DIR/summary.json`` (per factor level: median and 5–95 % with bootstrap confidence intervals,
failure rates and reasons), ``DIR/study.json`` and the figures. Local worker processes by
default (``--workers``, all cores); ``--ray`` runs the same runs as Ray tasks on a local Ray
instance, ``--ray ADDRESS`` on an existing cluster (``pip install -e '.[cluster]'``).
``--resume`` continues an interrupted study in DIR; ``--n`` and ``--set KEY=VALUE`` change the
spec for this call (a smaller pilot, another fixed key). The table is the same for any number of
workers (only the timing columns differ).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

NAME = "study"
HELP = "run a population study (sampled humans/objects/controllers) and summarise it"
DESCRIPTION = __doc__


def add_arguments(parser):
    parser.add_argument("--spec", required=True, help="study TOML file")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: all cores); with --ray the "
                        "number of CPUs of a local Ray instance")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="run as Ray tasks: a local instance, or the cluster at ADDRESS "
                        "(e.g. auto or ray://head:10001)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the study in --out (runs already in results.csv are "
                        "skipped)")
    parser.add_argument("--n", type=int, default=None, help="override the spec's n")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="add a fixed scenario key to the spec's [set] (dotted, e.g. "
                        "limits.max_tcp_speed=1.0); repeatable")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from ...system.study import load_study, run_study

    spec = load_study(args.spec)
    if args.n is not None or args.set:
        from ...system.overrides import parse_assignment

        spec = spec.with_changes(n=args.n, fixed=dict(parse_assignment(a) for a in args.set))
    res = run_study(spec, args.out, workers=args.workers, ray=args.ray is not None,
                    ray_address=args.ray or None, resume=args.resume,
                    progress=not args.quiet, log=print)
    if res.summary is None:
        print(f"incomplete: {len(res.rows)} of {spec.n_runs} runs; continue with --resume")
        return 1
    for name, g in res.summary["groups"].items():
        m = g["metrics"]["rms_interaction_force"]
        med = f"{m['median']:.2f} N (5-95 %: {m['p5']:.2f}-{m['p95']:.2f})" if m["n"] else "-"
        print(f"  {name}: {g['runs']} runs, failed {100 * g['failure_rate']:.1f} %, "
              f"rms force median {med}")
    for name, p in res.summary.get("paired", {}).items():
        c = p["relative_change"]["rms_interaction_force"]
        if c["n"]:
            print(f"  {name}: rms force change median {100 * c['median']:+.1f} % "
                  f"(5-95 %: {100 * c['p5']:+.1f} .. {100 * c['p95']:+.1f} %)")
    print(f"  summary: {os.path.join(args.out, 'summary.json')}")
    return 0
