"""The ``cocarry`` command line.

Each sub-command lives in its own module in :mod:`cocarry.cli.commands` and exposes

``NAME``           the sub-command's name (str),
``HELP``           a one-line description (str),
``add_arguments(parser)``   adds its options to an ``argparse`` parser,
``run(args) -> int``        does the work and returns the exit status.

Modules are discovered automatically, so adding a command means adding one file. Errors that are
the user's fault (:class:`ValueError`, including :class:`cocarry.errors.CocarryError`, and
``FileNotFoundError``) are reported as one line on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from .. import __version__

__all__ = ["build_parser", "main"]


def discover(package) -> list:
    """Modules of ``package`` (not starting with ``_``) that define ``NAME`` and ``run``, sorted
    by module name: the sub-commands in :mod:`cocarry.cli.commands` and the experiments in
    :mod:`cocarry.experiments`."""
    mods = []
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{package.__name__}.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    return mods


def _command_modules():
    from . import commands

    return discover(commands)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line naming the problem (exit status 2)."""

    def error(self, message):  # pragma: no cover - exercised through the CLI tests
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cocarry",
        description="Human-robot co-carrying with a UR10e: trajectories, intention prediction, "
        "impedance estimation, admittance control and simulation.",
    )
    parser.add_argument("--version", action="version", version=f"cocarry {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules():
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=getattr(mod, "DESCRIPTION", mod.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cocarry`` command."""
    return _end(_main(argv))


def _end(status: int) -> int:
    """``status``, or the end of the process with it when a robot connection left ur_rtde objects
    behind (their C++ threads abort the interpreter's shutdown with SIGABRT: a failed start
    exited -6 instead of 2; :func:`cocarry.robot.rtde_calls.exit_process`)."""
    rtde = sys.modules.get("cocarry.robot.rtde_calls")
    return rtde.exit_process(status, rtde.abandoned_objects()) if rtde is not None else status


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("cocarry: interrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"cocarry {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
