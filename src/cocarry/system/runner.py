"""Run a scenario: scene + simulated human + sim backend + pipeline, 500 Hz, with a full log.

:func:`run_scenario` returns a :class:`RunResult` (per-cycle log, metrics); :func:`write_run`
writes a run folder (``metrics.json``, ``signals.csv``, ``signals.npz``, the data dictionary
``signals.schema.json``, ``scenario.json`` and the figures of :mod:`cocarry.system.plots`);
:func:`load_run` reads one back. The loop is the compiled one,
:func:`cocarry.core.driver.run_cycles`, over the arrays of the Python objects built here.
"""

from __future__ import annotations

import contextlib
import gc
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ..core import driver
from ..core.log import COLUMNS, LOG
from ..errors import CocarryError
from .metrics import compute_metrics
from .scenario import Scenario
from .signals import signal_schema

__all__ = ["CONTROLLER_KEYS", "LOG_LAYOUT", "WORLD_KEYS", "CycleRecorder", "RunResult",
           "RUN_ARTEFACTS", "SIGNALS_FMT", "SimulatedHuman", "attach_human", "build_run",
           "load_run", "prepare", "run_folder", "run_scenario", "warm_up_kernels", "write_run"]

LOG_LAYOUT: dict[str, tuple[str, ...]] = COLUMNS
"""name -> column names in signals.csv (declared once, :data:`cocarry.core.log.COLUMNS`)."""

# which LOG_LAYOUT entries come from the controller side (state + pipeline output, what the real
# robot's loop logs too) and which from the simulated world (IK target, prediction, human)
CONTROLLER_KEYS = ("tcp", "force", "tcp_quat", "torque", "q", "wrench_raw", "p_c", "q_c", "p_d",
                   "adm_mass", "adm_damping", "adm_stiffness", "tank", "speed_limited", "ctrl_us")
WORLD_KEYS = ("x_hat", "q_ik", "hand", "hand_intended", "human_force", "human_mass",
              "human_damping", "human_stiffness")


@dataclass
class SimulatedHuman:
    """The simulated human attached to a :class:`~cocarry.robot.sim_backend.SimBackend`:
    ``coupling`` (its ``world_hook``) and ``intended`` ``(n + 1, 3)``, the human's intended hand
    position at every cycle [m, base frame]."""

    coupling: object
    intended: np.ndarray


def attach_human(scen: Scenario, model, backend, n: int) -> SimulatedHuman:
    """Build the scenario's simulated human (:class:`cocarry.human.HumanArm` following its
    intended path, with the ``[human]`` table's impedance and changes) and install its
    coupling as the backend's ``human``. Call before ``backend.start()``; ``n`` is the number
    of cycles.

    The one place that sets the human up: :func:`run_scenario` and ``cocarry run --dry-run``
    both use it, so the two runs are the same simulation."""
    from ..human.coupling import HumanCoupling

    # the human's hand starts at the far end of the object, along the tool z axis
    R0 = np.empty(9)
    mujoco.mju_quat2Mat(R0, np.asarray(scen["robot"]["home_quat"], float))
    hand0 = scen.start_position() + R0.reshape(3, 3)[:, 2] * scen["object"]["length"]
    human, intended = _human_for(scen, hand0, n, scen.dt)
    coupling = HumanCoupling(model, human)
    coupling.reset()
    backend.human = coupling
    return SimulatedHuman(coupling=coupling, intended=intended)


class CycleRecorder:
    """The per-cycle log of a run (:data:`LOG_LAYOUT`), one row per cycle.

    ``keys`` chooses the entries to allocate (default: all, plus ``t``).
    :meth:`controller` fills :data:`CONTROLLER_KEYS` from the state and the pipeline's output,
    :meth:`world` fills :data:`WORLD_KEYS` from the pipeline, the sim backend and the simulated
    human; call it after ``wait_period`` (row ``k`` holds the human during ``[t_k, t_k+1)``).
    Unfilled rows stay NaN.
    """

    def __init__(self, n: int, keys=None):
        keys = tuple(LOG_LAYOUT) if keys is None else tuple(keys)
        unknown = [k for k in keys if k not in LOG_LAYOUT]
        if unknown:
            raise CocarryError(f"CycleRecorder: unknown log entries {unknown}")
        self.log = {k: np.full((n, len(LOG_LAYOUT[k])), np.nan) for k in keys}
        self.log["t"] = np.full(n, np.nan)

    def controller(self, k: int, state, out, ctrl_us: float) -> None:
        """Row ``k`` of the controller-side entries."""
        log = self.log
        log["t"][k] = state.t
        log["tcp"][k] = state.tcp_position
        log["tcp_quat"][k] = state.tcp_quat
        log["q"][k] = state.q
        log["wrench_raw"][k] = state.wrench
        log["force"][k] = out.force
        log["torque"][k] = out.torque
        log["p_c"][k] = out.p_c
        log["q_c"][k] = out.q_c
        log["p_d"][k] = out.p_d
        log["adm_mass"][k] = out.mass
        log["adm_damping"][k] = out.damping
        log["adm_stiffness"][k] = out.stiffness
        log["tank"][k] = out.tank
        log["speed_limited"][k] = out.speed_limited
        log["ctrl_us"][k] = ctrl_us

    def world(self, k: int, pipeline, backend, human: SimulatedHuman) -> None:
        """Row ``k`` of the simulation-side entries."""
        log = self.log
        c = human.coupling
        log["x_hat"][k] = pipeline.x_hat
        log["q_ik"][k] = backend.q_desired
        log["hand"][k] = c.last_x
        log["hand_intended"][k] = human.intended[k]
        log["human_force"][k] = c.interaction
        hp = c.last_params
        log["human_mass"][k] = hp[0]
        log["human_damping"][k] = hp[1]
        log["human_stiffness"][k] = hp[2]

    def rows(self, m: int, keys=None) -> dict[str, np.ndarray]:
        """The first ``m`` rows of the chosen entries (default: all allocated)."""
        keys = self.log if keys is None else keys
        return {k: self.log[k][:m] for k in keys}


@dataclass
class RunResult:
    """A finished run: ``log[name]`` arrays of shape ``(n_cycles, k)`` (see :data:`LOG_LAYOUT`,
    plus ``t``), ``metrics`` (see :mod:`cocarry.system.metrics`) and the scenario.

    :meth:`columns` / :meth:`to_dataframe` give the log as ``signals.csv``'s columns (units,
    frames and meaning: :func:`cocarry.system.signals.signal_schema`, docs/api.md);
    :func:`load_run` reads a run folder back into a ``RunResult``."""

    scenario: Scenario
    log: dict[str, np.ndarray]
    metrics: dict
    info: dict = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        """``{column: (n,) float64}`` with the column names of ``signals.csv`` (``t``, ``x``,
        ``fx``, …, ``fh_x``, ``D_x``, …), in its order."""
        from .signals import signal_columns

        return signal_columns(self.log)

    def to_dataframe(self):
        """The log as a ``pandas.DataFrame``, one row per cycle, ``signals.csv``'s columns
        (all float64). pandas is optional: ``pip install pandas``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("RunResult.to_dataframe needs pandas, which is not installed: "
                              "pip install pandas") from None
        return pd.DataFrame(self.columns())


def _human_for(scen: Scenario, hand0: np.ndarray, n: int, dt: float):
    from ..human.arm import HumanArm, ParameterChange

    tr = scen["trajectory"]
    path = scen.intended_path()
    t = np.arange(n + 1) * dt
    tau = np.clip(t - tr["start_delay"], 0.0, float(path.times[-1]))
    pos = hand0 + path.evaluate(tau)
    vel = path.evaluate(tau, order=1)
    moving = ((t > tr["start_delay"]) & (t < tr["start_delay"] + path.times[-1]))[:, None]
    vel = np.where(moving, vel, 0.0)

    class _Samples:
        pass

    src = _Samples()
    src.t, src.position, src.velocity = t, pos, vel
    h = scen["human"]
    changes = [ParameterChange(t=c["t"], mass=c.get("mass"), damping=c.get("damping"),
                               stiffness=c.get("stiffness")) for c in h["changes"]]
    human = HumanArm(mass=h["mass"], damping=h["damping"], stiffness=h["stiffness"],
                     intention=src, changes=changes, dt=dt)
    return human, pos


def build_run(scen: Scenario, predictor=None, estimator=None):
    """Build the scene, backend, human coupling and pipeline of a scenario (not started);
    ``predictor`` / ``estimator`` objects replace the scenario's (:class:`Pipeline`)."""
    from .pipeline import Pipeline

    model, backend, n = _build_world(scen)
    return model, backend, Pipeline(scen, predictor=predictor, estimator=estimator), n


def _build_world(scen: Scenario):
    """The scene, the simulated robot and the number of cycles of a scenario."""
    from ..robot.sim_backend import DEFAULT_KD, DEFAULT_KP, SimBackend
    from ..trajectories import SensorNoise
    from .scene import build_scene, spec_of

    dt = scen.dt
    sub = scen["robot"]["substeps"]
    obj = scen["object"]
    model = build_scene(spec_of(scen))
    n = int(round(scen.duration / dt))
    noise = None
    s = scen["sensor"]
    if s["noise"]:
        fn = SensorNoise(std=tuple(s["noise_std"]), seed=scen.seed).sample(n + 1, dt)
        rng = np.random.default_rng(scen.seed + 1)
        tn = rng.standard_normal((n + 1, 3)) * s["torque_noise_std"]
        noise = np.hstack([fn, tn])
    massless = obj["kind"] == "massless"
    rb = scen["robot"]
    bias = [[b["t"], *b["force"]] for b in s["bias"]] or None
    backend = SimBackend(model, scen.start_position(), scen["robot"]["home_quat"], dt=dt,
                         substeps=sub, payload_mass=0.0 if massless else obj["mass"],
                         payload_com=[0.0, 0.0, obj["length"] / 2], wrench_noise=noise,
                         wrench_bias=bias,
                         kp=DEFAULT_KP * rb["pd_gain_scale"] ** 2,
                         kd=DEFAULT_KD * rb["pd_gain_scale"],
                         acceleration_feedforward=rb["acceleration_feedforward"])
    return model, backend, n


_CHILD = """
import json, sys
import numpy as np
from cocarry.robot.backend import RobotState
from cocarry.system.pipeline import Pipeline
from cocarry.system.scenario import scenario_from_dict
d = json.load(sys.stdin)
pipe = Pipeline(scenario_from_dict(d["scenario"], source=d["source"]))
x = np.asarray(d["x0"], float)
pipe.reset(RobotState(t=0.0, q=np.zeros(6), qd=np.zeros(6), tcp_position=x,
                      tcp_quat=np.array([0.0, 1.0, 0.0, 0.0]), wrench=np.zeros(6)))
"""


def prepare(scen: Scenario, log: Callable[[str], None] | None = None) -> bool:
    """Compile (or load from numba's disk cache) what a run of ``scen`` needs, before it starts;
    ``True`` if the cache was cold.

    On a cold cache (the first run after an install or an upgrade) the compile is split over two
    processes: a child builds the scenario's controller — compiling the entry points of its
    admittance, predictor and estimator — while this process compiles the loop itself
    (:func:`cocarry.core.driver.run_cycles`, typed from the entry signatures alone:
    :func:`~cocarry.core.driver.loop_signature`, with the IK, plant and human below it). The two
    halves cost about the same (~30 s of CPU each for the demo on this machine), so on two idle
    cores the cold start waits about half as long; the child's results reach this process
    through the disk cache. If the child fails, this process compiles its part itself. ``log``
    gets one line when the compile starts."""
    import subprocess
    import sys

    _, backend, _ = _build_world(scen)
    if driver.loop_cached(backend.mj):
        return False
    if log is not None:
        log("first run after an install: compiling the 500 Hz cycle (once; about a minute)")
    child = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        try:
            child.stdin.write(json.dumps({"scenario": scen.to_dict(), "source": scen.source,
                                          "x0": list(scen.start_position())}).encode())
            child.stdin.close()
        except OSError:         # the child died at once: nothing runs in parallel
            pass
        driver.run_cycles.compile(driver.loop_signature(backend.mj))
    except BaseException:   # Ctrl-C / SIGTERM (or a failure): do not wait for the child's compile
        child.kill()
        raise
    finally:
        child.wait()
    return True


@contextlib.contextmanager
def no_cyclic_gc():
    """No cyclic garbage collection inside a timed 500 Hz loop (a collection costs up to
    milliseconds and lands in a random cycle; the loop creates no reference cycles). Collects
    first and restores the previous state afterwards."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


PHYSICS_DIVERGED = "physics diverged (non-finite joint angles)"


def warm_up_kernels() -> None:
    """Compile (or load from numba's disk cache) the controller's compiled step now — before a
    real-time loop connects to a robot (a first compile takes tens of seconds; loading the
    cache well under a second). Every scenario's controller runs the same compiled functions,
    so one dummy cycle of the demo's pipeline is enough."""
    from ..robot.backend import RobotState
    from .builtin import builtin_scenario
    from .pipeline import Pipeline

    pipe = Pipeline(builtin_scenario("thesis-ch6"))
    st = RobotState(t=0.0, q=np.zeros(6), qd=np.zeros(6), tcp_position=np.array([0.5, 0, 0.5]),
                    tcp_quat=np.array([1.0, 0.0, 0.0, 0.0]), wrench=np.zeros(6))
    pipe.reset(st)
    pipe.step(st)


def run_scenario(scen: Scenario, progress: Callable[[float], None] | None = None, *,
                 predictor=None, estimator=None) -> RunResult:
    """Simulate a scenario at 500 Hz and return its log and metrics.

    ``progress(fraction)`` is called about 50 times during the run. The cycle is the compiled
    one (:func:`cocarry.core.driver.run_cycles`): the controller, the simulated UR10e and the
    human; a predictor or estimator that exists only in Python is called back from it.

    ``predictor`` / ``estimator``: your own objects with the online interface (``horizon``,
    ``reset(x0)``, ``step(x, f) -> x_hat``; ``reset()``, ``step(x, f) -> ImpedanceEstimate``;
    docs/api.md) instead of the scenario's named ones; the prediction's horizon is the
    object's. An exception raised in their ``reset``/``step`` stops the run and is raised as a
    :class:`CocarryError`. ``result.info["predictor"]`` / ``["estimator"]`` name what ran (and
    so do ``metrics["predictor"]`` / ``["estimator"]`` when an object was passed).
    """
    model, backend, pipeline, n = build_run(scen, predictor=predictor, estimator=estimator)
    plugins = [o for o in (pipeline.predictor, pipeline.estimator)
               if hasattr(o, "raise_error")]
    human = attach_human(scen, model, backend, n)
    state = backend.start()
    pipeline.reset(state)
    L = np.full((n, LOG.size), np.nan)
    status = np.zeros(1, np.int64)
    args = (pipeline.controller, pipeline.functions, backend.mj, backend.p, backend.s,
            *human.coupling.core_arrays)
    driver.run_cycles(0, 0, *args, L, status)   # compile (first run after an install) or load
    # chunks only to report progress (a chunk boundary changes nothing; each call costs the
    # dispatcher's typing of its arguments, ~1 ms)
    every = max(1, n // 50) if progress is not None else max(1, n)
    k = 0
    perf = time.perf_counter
    with no_cyclic_gc():
        wall0 = perf()
        while k < n:
            k = driver.run_cycles(k, min(n, k + every), *args, L, status)
            if status[0] != 0 or any(o.error is not None for o in plugins):
                break
            if progress is not None:
                progress(k / n)
        wall = perf() - wall0
    backend.stop()
    for o in plugins:
        o.raise_error()
    if progress is not None:
        progress(1.0)
    code = int(status[0])
    if code == driver.PHYSICS_DIVERGED:
        fault = PHYSICS_DIVERGED
    else:
        fault = pipeline.last_fault_text() if code else ""
    log = {"t": L[:k, LOG.offsets["t"]].copy()}
    for name in COLUMNS:
        log[name] = L[:k, LOG.ix._asdict()[name]].reshape(k, -1).copy()
    result = finish_run(scen, log, backend, model, n, wall=wall, fault=fault)
    pred = pipeline.predictor
    result.info["predictor"] = "none" if pred is None else pred.name
    result.info["estimator"] = pipeline.estimator.name
    # an object replaced the scenario's named component: scenario.json does not say what ran,
    # so the metrics (metrics.json) do
    for key, obj in (("predictor", predictor), ("estimator", estimator)):
        if obj is not None:
            result.metrics[key] = result.info[key]
    return result


def finish_run(scen: Scenario, log: dict, backend, model, n: int, *, wall: float,
               fault: str) -> RunResult:
    """The :class:`RunResult` of a finished loop: metrics from the log, the backend's IK and
    torque counters (more than 1 % IK misses is a fault)."""
    m = len(log["t"])
    metrics = compute_metrics(log, wall_time=wall, fault=fault,
                              v_limit=scen["limits"]["max_tcp_speed"], dt=scen.dt)
    metrics["ik_failures"] = int(backend.ik_failures)
    metrics["torque_saturated_steps"] = int(backend.torque_saturated)
    if backend.ik_failures > 0.01 * m and not fault:
        metrics["fault"] = f"IK missed the compliant pose in {backend.ik_failures} cycles"
        metrics["stable"] = False
    return RunResult(scenario=scen, log=log, metrics=metrics,
                     info={"n_planned": n, "model_timestep": model.opt.timestep})


RUN_ARTEFACTS = ("metrics.json", "scenario.json", "signals.npz", "signals.csv",
                 "signals.schema.json", "animation.gif", "recording.rrd")
"""The files of a run folder besides the figures (:data:`cocarry.system.plots.FIGURES`) and
``run.json``: what :class:`cocarry.outputs.RunFolder` removes from a reused folder."""


def run_folder(out: str | Path):
    """A :class:`cocarry.outputs.RunFolder` for :func:`write_run` (enter it before the run:
    that checks the folder is writable and removes a previous run's files)."""
    from ..outputs import RunFolder
    from .plots import FIGURES

    return RunFolder(out, artefacts=(*RUN_ARTEFACTS, *FIGURES))


def write_run(result: RunResult, out, *, plots: bool = True, csv: bool = True,
              animation: bool = False, log: Callable[[str], None] | None = None) -> Path:
    """Write a run folder; returns its path. ``animation`` renders ``animation.gif`` too.

    ``out``: a folder name, or an entered :func:`run_folder` (the CLI's way: its ``run.json``
    then says ``complete`` only when the command ends well). Every file is written atomically;
    ``metrics.json`` is written after the signals and figures, and ``run.json`` last."""
    from ..outputs import RunFolder, save_csv, save_npz, write_json

    if not isinstance(out, RunFolder):
        with run_folder(out) as folder:
            return write_run(result, folder, plots=plots, csv=csv, animation=animation,
                             log=log)
    folder = out
    save_npz(folder.file("signals.npz"), **result.log)
    write_json(folder.file("signals.schema.json"), signal_schema())
    if csv:
        cols = result.columns()
        save_csv(folder.file("signals.csv"), np.column_stack(list(cols.values())), list(cols),
                 fmt=SIGNALS_FMT)
    write_json(folder.file("scenario.json"), result.scenario.to_dict())
    if plots:
        from .plots import FIGURES, plot_run

        for name in FIGURES:   # recorded first: an interrupted run's figures are listed too
            folder.file(name)
        for p in plot_run(result, folder.path):
            if log:
                log(f"  figure {p}")
    if animation:
        from .render import render_animation

        msg = render_animation(result, folder.file("animation.gif"))
        if log:
            log(f"  {msg}")
    write_json(folder.file("metrics.json"), result.metrics)
    return folder.path


SIGNALS_FMT = "%#.9g"
"""The number format of ``signals.csv``: 9 significant digits, and every value keeps a decimal
point (0 is ``0.00000000``), so a constant column reads back as float, not int64."""


_RUN_FILES = ("signals.npz", "scenario.json", "metrics.json")


def load_run(path: str | Path) -> RunResult:
    """Read a run folder written by :func:`write_run` (``cocarry demo`` / ``simulate``) back
    into a :class:`RunResult`: the log from ``signals.npz`` (the same keys as
    :attr:`RunResult.log`), the scenario from ``scenario.json``, the metrics from
    ``metrics.json``; ``info["folder"]`` is the folder, ``info["overrides"]`` the ``--set``
    options its ``run.json`` records (when it does). ``load_run(dir).to_dataframe()`` has
    the columns of the folder's ``signals.csv``."""
    from .scenario import scenario_from_dict

    p = Path(path)
    if not p.is_dir():
        raise CocarryError(f"load_run: no run folder at {p}")
    missing = [f for f in _RUN_FILES if not (p / f).exists()]
    if missing:
        raise CocarryError(f"load_run: {p} is not a run folder: no {', '.join(missing)}")
    with np.load(p / "signals.npz") as z:
        log = {k: z[k] for k in z.files}
    lacking = [k for k in ("t", *LOG_LAYOUT) if k not in log]
    if lacking:
        raise CocarryError(f"load_run: {p / 'signals.npz'} is not a simulated run's log: no "
                           f"{', '.join(lacking)}")
    scen = scenario_from_dict(json.loads((p / "scenario.json").read_text()),
                              source=str(p / "scenario.json"), check_components=False)
    metrics = json.loads((p / "metrics.json").read_text())
    info = {"folder": str(p)}
    try:                # the --set overrides of the command that wrote it (run.json, if any)
        run = json.loads((p / "run.json").read_text())
        if isinstance(run, dict) and isinstance(run.get("overrides"), dict):
            info["overrides"] = run["overrides"]
    except (OSError, ValueError):
        pass
    return RunResult(scenario=scen, log=log, metrics=metrics, info=info)


def load_metrics(path: str | Path) -> dict:
    """Read a run folder's ``metrics.json``."""
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.json"
    if not p.exists():
        raise CocarryError(f"no metrics.json at {p}")
    return json.loads(p.read_text())
