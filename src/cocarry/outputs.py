"""Every file cocarry writes: atomic, strict JSON, and run folders that say whether they are done.

Use these instead of ``open(..., "w")``, ``Path.write_text``, ``np.savez``, ``np.savetxt`` or
``fig.savefig`` on the final name:

``write_text(path, text)`` / ``write_bytes(path, data)``   a whole file at once
``write_json(path, payload)``     strict JSON (see below); numpy scalars and arrays allowed
``save_npz(path, **arrays)``       ``np.savez_compressed`` (``compressed=False``: ``np.savez``)
``save_csv(path, data, header)``   ``np.savetxt`` with a header row, ``,`` separated
``with atomic_path(path) as tmp: writer(tmp)``   any other writer that takes a file name
                                  (``fig.savefig(tmp)``, ``imageio.mimsave(tmp, ...)``)
``check_writable(path)``           call before long work: fails now, not after an hour
``make_folder(path)``              the same for an output folder (created)
``RunFolder(path)``                a folder of results with a ``run.json`` status (below)

**Atomic.** A file is written to a hidden temporary name in its destination folder
(``.NAME.XXXX.partial.SUFFIX``: same folder, so the rename cannot cross file systems; same suffix,
so writers that choose the format by suffix still do), flushed to disk (fsync) and renamed onto
the final name (``os.replace``) only when complete; on any error or interrupt the temporary file
is removed. A reader therefore sees either the previous complete file or the new complete file,
never a half-written one — also on a full disk. A destination that exists and is not a regular
file (``/dev/null``, ``/dev/stdout``, a FIFO) is written directly (it cannot be replaced, and must
not be: as root, renaming onto ``/dev/full`` would replace the device). An existing symlink is
followed (its target is replaced, the link kept).

**Errors.** Any ``OSError`` while writing becomes :class:`cocarry.errors.OutputError` naming the
file and the reason (``cannot write runs/x/signals.csv: No space left on device``); the CLI
reports it as one line with exit status 4.

**Strict JSON.** ``NaN`` and ``±Infinity`` are not JSON (``json.loads`` in most languages and
``jq`` reject them). :func:`write_json` writes ``null`` in their place and, for a dict payload,
lists where it did so in a top-level ``"non_finite"`` key (JSON paths such as ``axes.x.rmse``),
so a missing value is never silent. Commands may add their own flag too (``cocarry predict``:
``"diverged": true``).

**Run folders.** :class:`RunFolder` (a context manager) is for commands that write several files
into one folder (``simulate``, ``demo``, ``run --out``):

* on entry it creates the folder (which also checks that it is writable, before the long work),
  **removes the previous run's artefacts** — the files listed in its ``run.json`` plus the
  ``artefacts`` names the command declares and leftover ``.*.partial.*`` files; nothing else in
  the folder is touched — and writes ``run.json`` with ``"status": "running"``;
* :meth:`RunFolder.file` names a file in the folder and records it in ``run.json``'s ``files``;
* on exit it rewrites ``run.json`` **last**: ``"complete"``, or ``"interrupted"`` (Ctrl-C,
  SIGTERM) / ``"failed"`` with the ``reason``, plus the command line, the start and end times
  (UTC), the cocarry version and the command's :attr:`RunFolder.info` (``simulate``, ``demo``
  and ``run``: ``"overrides"``, their ``--set`` options). The exception is not swallowed.

A folder whose ``run.json`` does not say ``complete`` (or that has none) holds no complete run;
``run.json`` of a process killed with ``kill -9`` still says ``running``.

Example (a new command)::

    from cocarry.outputs import RunFolder, write_json, save_npz
    with RunFolder(args.out, artefacts=("result.json", "log.npz")) as folder:
        ...long work...
        save_npz(folder.file("log.npz"), x=x)
        write_json(folder.file("result.json"), {"rms": rms})
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path

from .errors import CocarryError, OutputError

__all__ = ["RUN_JSON", "RunFolder", "atomic_path", "check_writable", "json_text", "make_folder",
           "save_csv", "save_npz", "set_command", "strict_json", "write_bytes", "write_json",
           "write_text"]

RUN_JSON = "run.json"
"""Name of a run folder's status file."""

_PARTIAL = ".partial"
_COMMAND: list[str] = []


def set_command(argv: Iterable[str]) -> None:
    """The command line recorded in ``run.json`` (the CLI sets it; default ``sys.argv``)."""
    _COMMAND[:] = [str(a) for a in argv]


def _command() -> str:
    import shlex

    return shlex.join(_COMMAND or ["cocarry", *sys.argv[1:]])


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        where = f" ({exc.filename})" if exc.filename else ""
        return f"{exc.strerror}{where}"
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text or type(exc).__name__


def _error(action: str, path, exc: OSError) -> OutputError:
    return OutputError(f"cannot {action} {path}: {exc.strerror or _reason(exc)}")


_UMASK: list[int] = []


def _file_mode() -> int:
    """Mode of a newly created file under the process's umask (mkstemp uses 0600)."""
    if not _UMASK:
        mask = os.umask(0)
        os.umask(mask)
        _UMASK.append(mask)
    return 0o666 & ~_UMASK[0]


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems do not support it on folders
        pass
    finally:
        os.close(fd)


def _destination(path: str | Path) -> tuple[Path, bool]:
    """The file to write and whether it is written in place (not a regular file)."""
    p = Path(path)
    if p.is_symlink():
        p = Path(os.path.realpath(p))
    try:
        st = p.stat()
    except FileNotFoundError:
        return p, False
    except NotADirectoryError:
        raise OutputError(f"cannot write {path}: a part of its folder is a file, not a "
                          "folder") from None
    except OSError as exc:
        raise _error("write", path, exc) from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"cannot write {path}: it is a folder")
    return p, not stat.S_ISREG(st.st_mode)


def _make_parent(p: Path, shown) -> None:
    parent = p.parent
    if parent.is_dir():
        return
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"cannot write {shown}: {parent} exists and is not a folder") from None
    except NotADirectoryError:
        raise OutputError(f"cannot write {shown}: a part of {parent} is a file, not a "
                          "folder") from None
    except OSError as exc:
        raise _error("create folder", parent, exc) from None


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary file name beside ``path``; rename it onto ``path`` when the block ends
    without an exception (after fsync), remove it otherwise. ``OSError`` -> :class:`OutputError`.
    """
    shown = path
    p, in_place = _destination(path)
    if in_place:
        try:
            yield p
        except OSError as exc:
            raise _error("write", shown, exc) from None
        return
    _make_parent(p, shown)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.",
                                        suffix=f"{_PARTIAL}{p.suffix}")
        os.close(fd)
        os.chmod(tmp_name, _file_mode())
    except OSError as exc:
        raise _error("write", shown, exc) from None
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise OutputError(f"cannot write {shown}: the writer did not create the file")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise _error("write", shown, exc) from None
    except BaseException:
        _unlink_quietly(tmp)
        raise
    _fsync_dir(p.parent)


def _unlink_quietly(p: Path) -> None:
    try:
        p.unlink(missing_ok=True)
    except OSError:
        pass


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``Path(path)``."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``Path(path)``."""
    return write_bytes(path, text.encode("utf-8"))


def strict_json(obj, where: str = "", found: list[str] | None = None):
    """``obj`` as plain JSON types: numpy scalars/arrays to Python, tuples to lists, paths to
    strings, non-finite floats to ``None`` (their JSON paths appended to ``found``)."""
    if found is None:
        found = []
    if isinstance(obj, dict):
        return {str(k): strict_json(v, f"{where}.{k}" if where else str(k), found)
                for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v, f"{where}[{i}]", found) for i, v in enumerate(obj)]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str | int):
        return obj
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        found.append(where or "$")
        return None
    if isinstance(obj, Path):
        return str(obj)
    import numpy as np

    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist(), where, found)
    if isinstance(obj, np.generic):
        return strict_json(obj.item(), where, found)
    if hasattr(obj, "__float__"):
        return strict_json(float(obj), where, found)
    raise TypeError(f"not JSON serialisable at {where or '$'}: {type(obj).__name__}")


def json_text(payload, indent: int | None = 2) -> str:
    """Strict JSON text of ``payload`` (see the module docstring: non-finite -> ``null``,
    listed under ``"non_finite"`` for a dict)."""
    found: list[str] = []
    clean = strict_json(payload, "", found)
    if found and isinstance(clean, dict):
        clean["non_finite"] = sorted(set(clean.get("non_finite") or []) | set(found))
    return json.dumps(clean, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"


def write_json(path: str | Path, payload, indent: int | None = 2) -> Path:
    """Write ``payload`` as strict JSON (:func:`json_text`) to ``path`` atomically."""
    return write_text(path, json_text(payload, indent))


def save_npz(path: str | Path, compressed: bool = True, **arrays) -> Path:
    """``np.savez_compressed`` (or ``np.savez``) to ``path`` atomically."""
    import numpy as np

    p = Path(path)
    if p.suffix != ".npz":
        raise CocarryError(f"{p}: an .npz file name is needed")
    with atomic_path(p) as tmp:
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
    return p


def save_csv(path: str | Path, data, header: Iterable[str], fmt: str = "%.9g",
             delimiter: str = ",") -> Path:
    """A CSV with one header row (``np.savetxt``) written atomically."""
    import numpy as np

    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=delimiter, fmt=fmt, header=delimiter.join(header),
                   comments="")
    return Path(path)


def check_writable(path: str | Path) -> Path:
    """Fail now (:class:`OutputError`) if the file ``path`` could not be written: its folder is
    created and a temporary file is created and removed in it. Call before long work."""
    p, in_place = _destination(path)
    if in_place:
        if not os.access(p, os.W_OK):
            raise OutputError(f"cannot write {path}: permission denied")
        return Path(path)
    _make_parent(p, path)
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=_PARTIAL)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise _error("write", path, exc) from None
    return Path(path)


def make_folder(path: str | Path) -> Path:
    """Create the folder ``path`` (and its parents) and check that files can be created in it,
    or raise :class:`OutputError`. Call before long work that writes into it."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"cannot write into {p}: it exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p, prefix=".cocarry-check.", suffix=_PARTIAL)
        os.close(fd)
        os.unlink(tmp)
    except (FileExistsError, NotADirectoryError):
        raise OutputError(f"cannot write into {p}: a part of it is a file, not a folder") \
            from None
    except OSError as exc:
        raise _error("write into", p, exc) from None
    return p


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


class RunFolder:
    """A folder of one run's results with a ``run.json`` status (see the module docstring).

    ``artefacts``: the names the command writes, removed from a reused folder even when it has
    no ``run.json`` (written by an older version). ``command``: the command line to record
    (default: what the CLI set with :func:`set_command`).
    """

    def __init__(self, path: str | Path, artefacts: Iterable[str] = (),
                 command: str | None = None):
        self.path = Path(path)
        self.artefacts = tuple(artefacts)
        self.command = command or _command()
        self.files: list[str] = []
        self.started: str | None = None
        self.status: str | None = None
        self.reason = ""
        self.removed: list[str] = []
        self.outcome: tuple[str, str] = ("complete", "")
        self.info: dict = {}
        """extra keys written into ``run.json`` (e.g. ``"overrides"``: the ``--set`` options of
        the run); JSON-serialisable values"""
        """status and reason written on a normal exit; a command may set it, e.g.
        ``("failed", "robot stopped: ...")`` when it ends without an exception but not well"""

    def __fspath__(self) -> str:
        return str(self.path)

    def __str__(self) -> str:
        return str(self.path)

    def __truediv__(self, name: str) -> Path:
        return self.file(name)

    # ------------------------------------------------------------------ life cycle
    def prepare(self) -> RunFolder:
        """Create the folder, remove the previous run's artefacts, mark it ``running``."""
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(f"cannot use {p} as a run folder: it exists and is not a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(f"cannot use {p} as a run folder: a part of it is a file") from None
        except NotADirectoryError:
            raise OutputError(f"cannot use {p} as a run folder: a part of it is a file, not a "
                              "folder") from None
        except OSError as exc:
            raise _error("create folder", p, exc) from None
        self._remove_previous()
        self.started = _now()
        self.status = "running"
        self._write_status()
        return self

    def _remove_previous(self) -> None:
        names = set(self.artefacts) | {RUN_JSON}
        prev = self.path / RUN_JSON
        if prev.is_file():
            try:
                old = json.loads(prev.read_text(encoding="utf-8"))
                listed = old.get("files", []) if isinstance(old, dict) else []
                names |= {n for n in listed if isinstance(n, str)}
            except (OSError, ValueError):
                pass
        for name in sorted(names):
            f = self.path / name
            # only plain names inside the folder (a run.json cannot make us delete elsewhere)
            if Path(name).name != name or name in ("", ".", ".."):
                continue
            if f.is_file() or f.is_symlink():
                try:
                    f.unlink()
                except OSError as exc:
                    raise _error("remove the previous run's", f, exc) from None
                self.removed.append(name)
        for f in self.path.glob(f".*{_PARTIAL}*"):
            _unlink_quietly(f)

    def file(self, name: str) -> Path:
        """``folder / name``, recorded as one of this run's files."""
        if name not in self.files:
            self.files.append(name)
        return self.path / name

    def finish(self, status: str = "complete", reason: str = "") -> None:
        """Write the final ``run.json`` (``complete``, ``interrupted`` or ``failed``)."""
        self.status, self.reason = status, reason
        self._write_status(final=True)

    def _write_status(self, final: bool = False) -> None:
        from . import __version__

        present = [n for n in self.files if (self.path / n).exists()]
        payload = {"status": self.status, "reason": self.reason, "command": self.command,
                   "started": self.started, "finished": _now() if final else None,
                   "cocarry_version": __version__, "files": present}
        payload.update({k: v for k, v in self.info.items() if k not in payload})
        write_json(self.path / RUN_JSON, payload)

    def __enter__(self) -> RunFolder:
        return self.prepare()

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc is None:
            self.finish(*self.outcome)
        else:
            if isinstance(exc, KeyboardInterrupt):
                status = "interrupted"
                reason = f"interrupted by {getattr(exc, 'signal_name', 'SIGINT (Ctrl-C)')}"
            else:
                status, reason = "failed", _reason(exc)
            try:
                self.finish(status, reason)
            except (OSError, CocarryError):  # e.g. the disk is still full: run.json says running
                pass
        return False
