"""cocarry.core.jit: importing the compiled kernels never fails because of numba's disk cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def test_kernels_import_and_run_without_a_writable_cache_location():
    # only numba's user-wide locator, pointed at a directory that cannot be created: numba
    # raises "cannot cache function ...: no locator available" at decoration time
    env = dict(os.environ, HOME="/proc/nonexistent", XDG_CACHE_HOME="/proc/nonexistent",
               NUMBA_CACHE_LOCATOR_CLASSES="UserWideCacheLocator",
               PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("NUMBA_CACHE_DIR", None)
    code = ("import numpy as np\n"
            "from cocarry.core import admittance, ik\n"
            "from cocarry.intention import arx\n"
            "print(type(ik.ik_solve._cache).__name__)\n"
            "e, z = np.eye(3), np.zeros(3)\n"
            "v = admittance.midpoint_velocities(e, e, e, e, e, e, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, "
            "0.0, 0.0, z, z, np.array([1.0, 0, 0, 0]), z, 0.002)\n"
            "print(v[0])\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    cache_kind, v0 = out.stdout.split()
    assert cache_kind == "NullCache"                       # fell back to in-memory compiling
    # (2M/h + D + h/2 K) v = f with M = D = K = 1: v = 1 / (1000 + 1 + 0.001)
    assert abs(float(v0) - 1.0 / 1001.001) < 1e-15


def _probe_package(tmp_path, name: str, files: dict[str, str]):
    """A package ``name`` with ``files`` in ``tmp_path`` and ``run()``: a fresh process that
    imports its module ``b`` and returns ``b.g()`` (numba's cache next to the modules)."""
    pkg = tmp_path / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for fname, text in files.items():
        (pkg / fname).write_text(text)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path), str(SRC), os.environ.get("PYTHONPATH", "")]))
    env.pop("NUMBA_CACHE_DIR", None)
    code = f"from {name} import b\nprint(b.g())\n"

    def run() -> int:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        return int(out.stdout.split()[-1])

    return pkg, run


def test_cache_is_invalidated_when_a_called_kernel_in_another_module_changes(tmp_path):
    # numba stamps a cached function with its own source file only; the cached code of g
    # contains f from another module, so without cocarry.core.jit's dependency stamp an edit of f
    # would keep returning the old value from the cache
    pkg, run = _probe_package(tmp_path, "cocarry_jit_probe", {
        "a.py": "from cocarry.core.jit import jit\n\n@jit\ndef f():\n    return 1\n",
        "b.py": "from cocarry.core.jit import jit\nfrom . import a\n\n"
                "@jit\ndef g():\n    return a.f() * 10\n"})
    assert run() == 10
    assert run() == 10                                      # loaded from the disk cache
    assert list((pkg / "__pycache__").glob("b.g-*.nbi"))
    (pkg / "a.py").write_text("from cocarry.core.jit import jit\n\n@jit\ndef f():\n    return 2\n")
    assert run() == 20


def test_cache_is_invalidated_when_a_constant_derived_from_another_module_changes(tmp_path):
    # numba freezes a global's value into the compiled code; when the global is computed at
    # import from another module's data (the compiled 500 Hz loop's log columns come from
    # runner.LOG_LAYOUT), neither source file of the compiled function changes, so without the
    # derived values in the stamp a cached g() would keep returning the old column
    pkg, run = _probe_package(tmp_path, "cocarry_jit_probe2", {
        "a.py": 'LAYOUT = {"a": 1, "b": 2}\n',
        "b.py": "from cocarry.core.jit import jit\nfrom .a import LAYOUT\n\n"
                'IDX = LAYOUT["b"]\n\n@jit\ndef g():\n    return IDX\n'})
    assert run() == 2
    assert run() == 2                                       # loaded from the disk cache
    assert list((pkg / "__pycache__").glob("b.g-*.nbi"))
    (pkg / "a.py").write_text('LAYOUT = {"z": 0, "a": 1, "b": 7}\n')
    assert run() == 7


def test_dependency_stamp_is_the_same_in_every_process():
    # the stamp must not contain anything process-specific (an address, an object repr), or
    # every process would recompile the compiled loop
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = ("from cocarry.core import driver\n"
            "print(driver.run_cycles._cache._cache_file._source_stamp[1])\n")
    stamps = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        stamps.append(out.stdout.split()[-1])
    assert stamps[0] == stamps[1] and len(stamps[0]) == 40


def test_compiled_loop_stamp_follows_the_log_layout():
    # the loop writes the log columns at the offsets of core.log.LOG, frozen into its code as a
    # namedtuple of slices: a changed layout must not load the old cached loop (it would fill
    # the wrong columns)
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = ("import sys\n"
            "from cocarry.core import log, layout\n"
            "if sys.argv[1] == '1':\n"
            "    log.LOG = layout.Layout('log', extra=1, **log.LOG.shapes)\n"
            "from cocarry.core import driver\n"
            "print(driver._L.tcp.start, driver.run_cycles._cache._cache_file._source_stamp[1])\n")
    res = []
    for arg in ("0", "1"):
        out = subprocess.run([sys.executable, "-c", code, arg], env=env, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        res.append(out.stdout.split()[-2:])
    assert res[0][0] == "1" and res[1][0] == "2"            # the layout did move the columns
    assert res[0][1] != res[1][1]
