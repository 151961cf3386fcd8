"""The ``cocarry`` command line.

Each sub-command lives in its own module in :mod:`cocarry.cli.commands` and exposes

``NAME``           the sub-command's name (str),
``HELP``           a one-line description (str),
``add_arguments(parser)``   adds its options to an ``argparse`` parser,
``run(args) -> int``        does the work and returns the exit status.

Modules are discovered automatically, so adding a command means adding one file.

:func:`main` is the one error path: every expected failure ends as one line on stderr,
``cocarry <command>: error: <what went wrong>`` (or ``cocarry <command>: interrupted ...``), with
the exit status of :data:`EXIT_STATUS` (table in ``docs/cli.md``); a traceback only with
``cocarry --debug`` or ``COCARRY_DEBUG=1``. SIGTERM is handled like Ctrl-C. Commands write their
files with :mod:`cocarry.outputs` (atomic, strict JSON, run folders with a status).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys

from .. import __version__

__all__ = ["EXIT_STATUS", "build_parser", "console_main", "main"]

EXIT_STATUS = {
    0: "done",
    1: "done, but the result is bad: `simulate`'s run was not stable",
    2: "bad input: arguments, input files, scenario (the message names the problem); `run` / "
       "`record`: the robot could not be reached or refused to start",
    3: "`run --robot` / `record`: the robot was stopped by a safety rule or a robot fault",
    4: "an output could not be written (folder, permission, full disk, device): nothing that "
       "looks complete is left",
    70: "internal error: a bug in cocarry (or out of memory); `--debug` shows the traceback",
    130: "interrupted (Ctrl-C or SIGTERM); a run folder's run.json says `interrupted`",
}
"""Exit statuses of ``cocarry`` (``docs/cli.md`` shows this table)."""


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
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error (anywhere on the command line; "
                        "also: COCARRY_DEBUG=1)")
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


def _sigterm(signum, frame):
    from ..errors import Terminated

    raise Terminated


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror and not isinstance(exc, ValueError):
        return f"{exc.strerror}: {exc.filename}" if exc.filename else exc.strerror
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _failure(exc: BaseException) -> tuple[int, str]:
    """Exit status and one-line message of an exception that ended a command."""
    from ..errors import OutputError

    if isinstance(exc, KeyboardInterrupt):
        return 130, f"interrupted by {getattr(exc, 'signal_name', 'SIGINT (Ctrl-C)')}"
    if isinstance(exc, OutputError):
        return 4, f"error: {_one_line(exc)}"
    if isinstance(exc, ValueError | FileNotFoundError | IsADirectoryError | NotADirectoryError
                  | PermissionError):
        return 2, f"error: {_one_line(exc)}"
    if isinstance(exc, OSError):
        return 4, f"error: {_one_line(exc)}"
    if isinstance(exc, MemoryError):
        return 70, "error: out of memory"
    return 70, (f"internal error (a bug; `cocarry --debug ...` shows where): "
                f"{type(exc).__name__}: {_one_line(exc)}")


def main(argv: list[str] | None = None) -> int:
    """Run the ``cocarry`` command with ``argv`` (default: the process's arguments) and return
    its exit status (see the module docstring for the error path). Safe to call in-process
    (tests, scripts): it never ends the process; the executable is :func:`console_main`."""
    return _main(argv)


def console_main() -> int:
    """The ``cocarry`` executable (console script, ``python -m cocarry``): :func:`main` on the
    process's arguments, then :func:`_end`, which may end the process. Not for in-process
    callers: an ``os._exit`` there would end the caller (a test run) with the command's status."""
    status = _main(None)
    if status == 130:       # interrupted: end now, not through the shutdown of a half-done run
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    return _end(status)


def _end(status: int) -> int:
    """``status``, or the end of the process with it when a robot connection left ur_rtde objects
    behind (their C++ threads abort the interpreter's shutdown with SIGABRT: a failed start
    exited -6 instead of 2; :func:`cocarry.robot.rtde_calls.exit_process`)."""
    rtde = sys.modules.get("cocarry.robot.rtde_calls")
    return rtde.exit_process(status, rtde.abandoned_objects()) if rtde is not None else status


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    # --debug is taken anywhere on the line (also after a command or an experiment's name)
    debug = "--debug" in argv or os.environ.get("COCARRY_DEBUG", "") not in ("", "0")
    argv = [a for a in argv if a != "--debug"]
    prog = "cocarry"
    try:
        old = signal.signal(signal.SIGTERM, _sigterm)
    except ValueError:  # not the main thread
        old = None
    try:
        parser = build_parser()       # imports every command: Ctrl-C here is handled too
        args = parser.parse_args(argv)
        if not getattr(args, "_run", None):
            parser.print_help()
            return 2
        prog = f"cocarry {args.command}"
        if getattr(args, "experiment", None):
            prog += f" {args.experiment}"
        from ..outputs import set_command

        set_command(["cocarry", *argv])
        return int(args._run(args) or 0)
    except Exception as exc:  # noqa: BLE001 - the one error path
        return _report(prog, exc, debug)
    except KeyboardInterrupt as exc:
        return _report(prog, exc, debug)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _report(prog: str, exc: BaseException, debug: bool) -> int:
    status, msg = _failure(exc)
    try:
        if debug:
            import traceback

            traceback.print_exception(exc)
        print(f"{prog}: {msg}", file=sys.stderr)
    except (OSError, ValueError):  # stderr closed
        pass
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console_main())
