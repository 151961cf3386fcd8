"""``cocarry experiment NAME``: run a reproduction or comparison from :mod:`cocarry.experiments`.

Every module in :mod:`cocarry.experiments` that defines ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int`` becomes ``cocarry experiment NAME``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil

NAME = "experiment"
HELP = "run a thesis reproduction or comparison experiment (writes Markdown and PNG figures)"


def _experiments():
    from ... import experiments

    mods = []
    for info in sorted(pkgutil.iter_modules(experiments.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{experiments.__name__}.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    return mods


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
