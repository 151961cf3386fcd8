"""The compiled core against the reference replays recorded before the one-implementation
redesign (``tests/data/reference``: ``record.py`` says how), and the same source run as plain
Python (``NUMBA_DISABLE_JIT=1``) against the compiled one.

Tolerances (the largest |difference| over the 2000 samples of a closed-loop thesis-ch6 run):

* ``hold``, ``cv``, ``narx``, ``minjerk``, ``minjerk-rates``, ``human-inverse``: 1e-12 m (and
  m/s, m/s²; minjerk with ``spread = false``, its fit within the refit cycle as recorded: the
  default spreads it over 6 cycles, ``tests/intention/test_minjerk_predictor.py``)
  m/s, m/s²). The same equations; only the association of a few sums and products changed
  (e.g. ``t³`` as ``t·t·t`` instead of ``pow``, the network's pre-activation summed in input
  order), i.e. rounding of a few ulp of metre-sized values. The minimum-jerk grid search could
  in principle switch to another cell on a tie of residuals; it does not on this run.
* ``arx-online``: 1e-10 m. The forecast recursion replaced ``scipy.signal.lfilter`` (another
  summation order) and the RLS update's sums are loops instead of ``einsum``; the recursion
  over the 25-sample horizon and the covariance update accumulate those roundings (measured
  1.7e-13 m).
* ``arx-thesis`` (with and without ``stagger``), ``arx``: 1e-7 m. The fits are the same LAPACK
  routines (scipy's ``dgelsy``; ``dgelsd``, which ``np.linalg.lstsq`` calls) on the same
  regressors, and reproduce the recording bit for bit on this machine; but a least-squares
  solution moves by up to ``cond(X) · eps`` relative when anything below it rounds otherwise
  (another LAPACK/BLAS build or CPU kernel). The test checks the premise: ``cond(X) < 1e9`` on
  the na = 5 windows of this run (measured ≤ 4e8; noisy closed-loop data, not the cond ≈ 1e16
  exact thesis trajectories, whose protocol tests check a property instead: µm-exact or
  flagged diverged), so ~1e-7 relative on the coefficients and ≤ 0.1 µm on the predictions.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cocarry.intention import NAMES, make_predictor

HERE = Path(__file__).resolve().parent
REF = HERE.parents[0] / "data" / "reference" / "replays.npz"
SRC = HERE.parents[1] / "src"

# the cases of record.py: name, horizon, settings, tolerance [m]. The replays were recorded
# before the cv fallback (``guard``, issue 15) existed: they are the models' own predictions,
# so the guarded predictors run with it off here (tests/intention/test_direct_mix.py tests it)
CASES = {
    "arx-thesis": ("arx-thesis", 50, {"stagger": True}, 1e-7),
    "arx-thesis-nostagger": ("arx-thesis", 50, {}, 1e-7),
    "arx": ("arx", 50, {"guard": False}, 1e-7),
    "arx-online": ("arx-online", 25, {"guard": False}, 1e-10),
    "narx": ("narx", 10, {}, 1e-12),
    "minjerk": ("minjerk", 50, {"spread": False, "guard": False}, 1e-12),
    "cv": ("cv", 20, {"window": 5}, 1e-12),
    "hold": ("hold", 10, {}, 1e-12),
    "minjerk-rates": ("minjerk-rates", 50, {"spread": False, "guard": False}, 1e-12),
    "human-inverse": ("human-inverse", 50, {"stiffness": 400.0, "damping": 40.0}, 1e-12),
}


@pytest.fixture(scope="module")
def replays():
    with np.load(REF) as z:
        return {k: z[k] for k in z.files}


def _run(pred, x, f) -> np.ndarray:
    """Position, velocity, acceleration after every sample, ``(n, 9)``."""
    pred.reset(x[0])
    rows = np.empty((len(x), 9))
    for k in range(len(x)):
        rows[k, :3] = pred.step(x[k], f[k])
        rows[k, 3:6], rows[k, 6:] = pred.velocity, pred.acceleration
    return rows


@pytest.mark.parametrize("case", list(CASES))
def test_core_reproduces_the_recorded_replay(replays, case):
    name, H, settings, tol = CASES[case]
    ref = replays[f"pred/{case}"]
    got = _run(make_predictor(name, H, 0.002, **settings), replays["x"], replays["f"])
    assert np.abs(got[:, :3] - ref[:, :3]).max() <= tol
    if ref.shape[1] == 9 and np.isfinite(ref[:, 3:]).all():      # minjerk-rates: the rates
        assert np.abs(got[:, 3:6] - ref[:, 3:6]).max() <= tol
        assert np.abs(got[:, 6:] - ref[:, 6:]).max() <= 100 * tol   # m/s², ~1/T larger
    if name != "hold":
        assert np.abs(got[:, :3] - replays["x"]).max() > 1e-4    # the case predicts motion


def test_arx_replay_windows_are_well_conditioned(replays):
    """The premise of the arx-thesis tolerance above (module docstring)."""
    x, f = replays["x"], replays["f"]
    for k in range(100, len(x) + 1, 100):
        w = slice(max(0, k - 500), k)
        for i in range(3):
            y, u = x[w, i], f[w, i]
            X = np.column_stack([-y[5 - j:len(y) - j] for j in range(1, 6)] + [u[4:-1]])
            assert np.linalg.cond(X) < 1e9


# ------------------------------------------------------------------ NUMBA_DISABLE_JIT=1
N_PLAIN = 400
"""Samples of the replay input for the plain-Python run (the slow one)."""


def plain_cases() -> dict:
    """Every predictor, with settings that keep the plain-Python run short."""
    from cocarry.trajectories import MinimumJerkTrajectory

    dt = 0.002
    path = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.1, -0.05, 0.02]], [0.0, 0.5])
    tau = np.minimum(np.arange(252) * dt, 0.5)
    inside = ((tau > 0) & (tau < 0.5))[:, None]
    motion = {"position": path.evaluate(tau), "start_delay": 0.1,
              "velocity": np.where(inside, path.evaluate(tau, order=1), 0.0)}
    small_mj = {"window": 0.2, "n_durations": 6, "n_phases": 5, "refit": 25}
    return {
        "hold": ("hold", {}), "cv": ("cv", {"window": 3}),
        "arx-thesis": ("arx-thesis", {"stagger": True}), "arx": ("arx", {"window": 200}),
        "arx-online": ("arx-online", {"coupled": True}), "narx": ("narx", {}),
        "sbl": ("sbl", {}), "minjerk": ("minjerk", small_mj),
        "minjerk-rates": ("minjerk-rates", small_mj),
        "human-inverse": ("human-inverse", {"acc_mass": 2.0}),
        "direct": ("direct", {}), "mix": ("mix", {}),
        "oracle": ("oracle", {**motion, "acceleration": np.where(
            inside, path.evaluate(tau, order=2), 0.0)}),
        "oracle-freehand": ("oracle-freehand", {**motion, "mass": 2.0, "damping": 40.0,
                                                "stiffness": 400.0}),
    }


def run_plain_cases(x, f) -> dict:
    return {key: _run(make_predictor(name, 10, 0.002, **settings), x, f)
            for key, (name, settings) in plain_cases().items()}


def test_plain_python_gives_the_compiled_result(replays, tmp_path):
    x, f = replays["x"][:N_PLAIN], replays["f"][:N_PLAIN]
    assert set(plain_cases()) == set(NAMES)
    out = tmp_path / "plain.npz"
    _python("import sys, numpy as np\n"
            f"sys.path.insert(0, {str(HERE)!r})\n"
            "import numba\n"
            "assert numba.config.DISABLE_JIT\n"
            "from cocarry.core.predictor import predictor_run\n"
            "assert not hasattr(predictor_run, 'py_func')   # really plain Python\n"
            "from test_reference_replays import run_plain_cases, REF, N_PLAIN\n"
            "z = np.load(REF)\n"
            "res = run_plain_cases(z['x'][:N_PLAIN], z['f'][:N_PLAIN])\n"
            f"np.savez({str(out)!r}, **res)\n", NUMBA_DISABLE_JIT="1")
    compiled = run_plain_cases(x, f)
    with np.load(out) as plain:
        for key, got in compiled.items():
            np.testing.assert_allclose(plain[key], got, rtol=1e-12, atol=1e-14, err_msg=key)
            if key != "hold":
                assert np.abs(got[:, :3] - x).max() > 1e-6, key    # it predicts motion


def test_predictor_dispatcher_cache_stamp_is_the_same_in_every_process():
    """numba's disk cache of the dispatcher must load in the next process: its stamp holds
    nothing process-specific (e.g. the address of the LAPACK routine; a recompile costs
    ~20 s)."""
    code = ("from cocarry.core import pred_arx\n"
            "print(pred_arx.arx_step._cache._cache_file._source_stamp[1])\n")
    first, second = (_python(code).split()[-1] for _ in range(2))
    assert first == second and len(first) == 40


def _python(code: str, **env) -> str:
    """Run ``code`` in a fresh interpreter (this ``src`` first on the path, ``env`` added);
    its stdout."""
    env = dict(os.environ, **env,
               PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout
