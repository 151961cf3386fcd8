"""``cocarry experiment NAME``: run a reproduction or comparison from :mod:`cocarry.experiments`.

Every module in :mod:`cocarry.experiments` that defines ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int`` becomes ``cocarry experiment NAME``.
"""

from __future__ import annotations

import argparse

NAME = "experiment"
HELP = "run a thesis reproduction or comparison experiment (writes Markdown and PNG figures)"


def _experiments():
    from ... import experiments
    from .. import discover

    return discover(experiments)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="experiment", metavar="NAME", parser_class=type(parser))
    for mod in _experiments():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION",
                                                                          mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_experiment_run=mod.run)
    parser.set_defaults(_parser=parser)


def run(args) -> int:
    fn = getattr(args, "_experiment_run", None)
    if fn is None:
        args._parser.print_help()
        return 2
    return int(fn(args) or 0)
