"""Rerun recordings (``.rrd``) of a run: the 3-D scene and every logged signal on one timeline.

The one module that talks to Rerun (``rerun-sdk``, the optional extra ``cocarry[view]``); used by
``cocarry simulate / demo / run / record --rerun [FILE.rrd] [--rerun-spawn]`` and by
``cocarry view RUN_DIR``. Without Rerun installed, :func:`require_rerun` raises a one-line
:class:`~cocarry.errors.CocarryError` that says how to install it.

**When it logs.** Always from the recorded arrays, after the loop has ended (:func:`log_run`
takes the per-cycle log of :class:`~cocarry.system.runner.RunResult` /
:class:`~cocarry.robot.rtde_loop.LoopResult` or a ``signals.npz``): nothing is added to the
500 Hz cycle, on the simulation as on the real robot, and the recording cannot change a run.
``--rerun-spawn`` opens the written file in a viewer it starts (``rerun`` on ``PATH``), or,
without a file, streams the recording to a viewer it starts.
The columnar API (``send_columns``) logs each signal in one call; its cost is measured by
``python benchmarks/rerun_logging.py`` (docs/system.md).

**Contents** (timeline ``time``: the run's ``t`` [s]; on the robot the controller's timestamp,
``t_0 + k dt``):

* ``/ur10e/**`` the scene's MJCF (UR10e links as their geoms, the carried object, the hand's
  point mass), logged by :mod:`rerun.mjcf`; its joint transforms ``/tf/<joint>`` (Rerun's MJCF
  kinematics of the logged joint angles ``q``) every :data:`SCENE_EVERY`-th sample (50 Hz: the
  viewer draws at most a few tens of frames per second) plus the last one.
* ``/world/**`` (frame ``world`` = the robot's base frame): the human figure
  (:mod:`cocarry.system.figure`) and hand, the intended hand path (static) and the intended hand
  position, arrows for the human's force at the hand and the robot's measured (compensated,
  filtered) force at the TCP (scale :func:`~cocarry.system.figure.force_scale`), the actual and
  compliant TCP poses as
  axes (frames ``tcp_actual`` / ``tcp_compliant``), the desired position ``p_d`` and an arrow
  from the TCP to the predicted position ``x̂`` (where the prediction exists); same decimation.
* ``/signals/<figure>/<entry>`` every logged entry at every sample (scalars, one series per
  column, named like the columns of ``signals.csv``), grouped as the figures of
  :mod:`cocarry.system.plots` (:data:`~cocarry.system.plots.FIGURE_SIGNALS`); entries of no
  figure (e.g. the real robot's ``robot_t``, ``qd``, ``cmd_p``) under ``/signals/other``; the
  tracking error and the TCP speed of :func:`~cocarry.system.metrics.derived_signals`.
* a blueprint: the 3-D view beside the force, intention, impedance and energy-tank plots.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CocarryError
from .figure import force_scale

__all__ = ["INSTALL_HINT", "RERUN_VERSION", "SCENE_EVERY", "RerunTarget", "add_rerun_arguments",
           "check_rerun_installed",
           "load_run_dir", "log_from_trajectory", "log_run", "record_run",
           "require_rerun",
           "target_from_args"]

RERUN_VERSION = ">=0.46,<0.47"
INSTALL_HINT = f"pip install 'cocarry[view]' (or: pip install 'rerun-sdk{RERUN_VERSION}')"
SCENE_EVERY = 10
"""The 3-D scene is logged every this many samples (500 Hz / 10 = 50 Hz); the signals at all."""
TIMELINE = "time"


_MISSING = f"Rerun recordings need the optional Rerun SDK, which is not installed: {INSTALL_HINT}"


def require_rerun():
    """Import and return ``rerun``, or raise a one-line :class:`CocarryError` saying how to
    install it."""
    try:
        import rerun
    except ImportError:
        raise CocarryError(_MISSING) from None
    return rerun


def check_rerun_installed() -> None:
    """The same check without importing Rerun (its import starts threads of its own: a command
    checks before its 500 Hz loop, and imports Rerun only after it)."""
    import importlib.util
    import sys

    if "rerun" in sys.modules:
        if sys.modules["rerun"] is None:
            raise CocarryError(_MISSING)
        return
    if importlib.util.find_spec("rerun") is None:
        raise CocarryError(_MISSING)


# --- command-line options (one definition for every command) -----------------------------------

@dataclass(frozen=True)
class RerunTarget:
    """Where a recording goes: a file (``path``) and/or a viewer started for it (``spawn``)."""

    path: Path | None
    spawn: bool


def add_rerun_arguments(parser) -> None:
    """``--rerun [FILE.rrd]`` and ``--rerun-spawn``."""
    parser.add_argument("--rerun", nargs="?", const="", default=None, metavar="FILE.rrd",
                        help="write a Rerun recording of the run (scene + every signal); "
                        "default file: recording.rrd in the run folder (needs cocarry[view])")
    parser.add_argument("--rerun-spawn", action="store_true",
                        help="stream the recording to a Rerun viewer started for it")


def target_from_args(args, default: str | Path | None) -> RerunTarget | None:
    """The :class:`RerunTarget` of the parsed options (``None``: no recording). ``default`` is
    the file for a bare ``--rerun`` (``None``: there is none, e.g. no run folder). Checks that
    Rerun is installed and the file name, so that a bad option fails before a run starts."""
    given = getattr(args, "rerun", None)
    spawn = bool(getattr(args, "rerun_spawn", False))
    if given is None and not spawn:
        return None
    check_rerun_installed()
    path = None
    if given:
        path = Path(given)
    elif given == "":
        if default is None:
            raise CocarryError("--rerun: give the recording's file name (FILE.rrd); this run "
                               "has no folder to put it in")
        path = Path(default)
    if path is not None:
        if path.suffix != ".rrd":
            raise CocarryError(f"--rerun: expected a .rrd file name, got {str(path)!r}")
        if path.exists() and path.is_dir():
            raise CocarryError(f"--rerun: {path} is a folder")
    return RerunTarget(path=path, spawn=spawn)


# --- inputs ------------------------------------------------------------------------------------

def load_run_dir(folder: str | Path) -> tuple[dict, dict | None]:
    """The log (``signals.npz``) and scenario (``scenario.json``, ``None`` when absent) of a run
    folder, checked: a one-line :class:`CocarryError` names what is missing or malformed."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CocarryError(f"run folder {folder}: not a folder")
    sig = folder / "signals.npz"
    if not sig.is_file():
        raise CocarryError(f"run folder {folder}: no signals.npz (is this a run folder?)")
    try:
        with np.load(sig, allow_pickle=False) as z:
            log = {k: z[k] for k in z.files}
    except Exception as exc:
        raise CocarryError(f"{sig}: cannot read ({type(exc).__name__}: {exc})") from None
    scen = None
    sj = folder / "scenario.json"
    if sj.is_file():
        try:
            scen = json.loads(sj.read_text())
        except (OSError, ValueError) as exc:
            raise CocarryError(f"{sj}: not valid JSON ({exc})") from None
        if not isinstance(scen, dict):
            raise CocarryError(f"{sj}: expected a JSON object (a scenario)")
    return log, scen


def _checked(log: dict) -> tuple[dict, int]:
    if "t" not in log:
        raise CocarryError("log: no 't' (time) entry")
    t = np.asarray(log["t"], float)
    if t.ndim != 1 or len(t) < 1:
        raise CocarryError(f"log: 't' must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise CocarryError("log: 't' must be finite and strictly increasing")
    n = len(t)
    out = {"t": t}
    for k, v in log.items():
        if k == "t":
            continue
        a = np.asarray(v)
        if a.dtype.kind not in "fiub":
            raise CocarryError(f"log: entry {k!r} is not numeric ({a.dtype})")
        a = a.astype(float).reshape(len(a), -1) if a.ndim else a
        if a.ndim != 2 or a.shape[0] != n:
            raise CocarryError(f"log: entry {k!r} has shape {np.shape(v)}, expected ({n}, k) "
                               f"like 't' ({n} samples)")
        out[k] = a
    if "q" in out and out["q"].shape[1] != 6:
        raise CocarryError(f"log: 'q' must have 6 joint columns, got {out['q'].shape[1]}")
    return out, n


def log_from_trajectory(traj) -> dict:
    """The log of a hand-guided recording (``cocarry record``:
    :class:`~cocarry.trajectories.Trajectory` of :class:`~cocarry.robot.rtde_recorder.Recording`):
    ``t`` (from the first sample), ``tcp``, ``tcp_quat``, ``q``, ``wrench_raw`` (base axes) and
    its extras (``qd``, the TCP-frame wrench, ``t_robot``)."""
    log = {"t": np.asarray(traj.t, float)}
    for key, attr in (("tcp", "position"), ("tcp_quat", "orientation"), ("q", "joints")):
        v = getattr(traj, attr, None)
        if v is not None:
            log[key] = np.asarray(v, float)
    if traj.force is not None and traj.torque is not None:
        log["wrench_raw"] = np.hstack([traj.force, traj.torque])
    ex = dict(traj.extras or {})
    qd = [ex.pop(f"qd{i}") for i in range(1, 7) if f"qd{i}" in ex]
    if len(qd) == 6:
        log["qd"] = np.column_stack(qd)
    tcp_axes = [f"{a}{x}_tcp" for a in "ft" for x in "xyz"]
    if all(c in ex for c in tcp_axes):
        log["wrench_tcp"] = np.column_stack([ex.pop(c) for c in tcp_axes])
    for k, v in ex.items():
        log[k] = np.asarray(v, float)[:, None]
    return log


# --- the recording -----------------------------------------------------------------------------

def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    # the project's quaternions are [w, x, y, z]; Rerun's Quaternion takes [x, y, z, w]
    return np.column_stack([q_wxyz[:, 1:4], q_wxyz[:, 0]])


def _scene_xml(scenario) -> str:
    from ..robot import ur10e_model as um
    from .scene import SceneSpec, scene_spec, spec_of

    if scenario is None:
        return um.build_xml()
    if isinstance(scenario, dict):
        from .scenario import scenario_from_dict

        try:
            scenario = scenario_from_dict(scenario, source="scenario.json",
                                          check_components=False)
        except CocarryError:
            # a run folder of an older version whose scenario no longer validates: its object
            # and hand are all the scene needs
            scenario = _scene_of_raw(scenario)
    ms = scene_spec(spec_of(scenario) if not isinstance(scenario, SceneSpec) else scenario)
    ms.compile()   # to_xml needs the compiled spec
    return ms.to_xml()


_MAIN_PLOTS = (   # the plots beside the 3-D view: (name, entities), one unit per plot
    ("forces [N]: human (truth) and measured", ("human_force/human_force", "human_force/force")),
    ("hand: intended vs actual [m]", ("intention_vs_robot/hand_intended",
                                      "intention_vs_robot/hand")),
    ("damping [N·s/m]: admittance vs human", ("impedance/adm_damping", "impedance/human_damping")),
    ("energy tank [J]", ("energy_tank/tank",)),
)


def _scene_of_raw(raw: dict):
    from .scene import SceneSpec

    obj, hum, d = raw.get("object") or {}, raw.get("human") or {}, SceneSpec()
    try:
        return SceneSpec(object_kind=str(obj.get("kind", d.object_kind)),
                         length=float(obj.get("length", d.length)),
                         mass=float(obj.get("mass", d.mass)),
                         radius=float(obj.get("radius", d.radius)),
                         hand_mass=float(np.mean(hum.get("mass", d.hand_mass))))
    except (TypeError, ValueError):
        raise CocarryError("scenario.json: no usable [object] table for the scene") from None


def _blueprint(rr, groups: dict[str, list[str]]):
    """The viewer's layout: the 3-D scene beside the main plots; every figure's group in tabs."""
    import rerun.blueprint as rrb

    plots = []
    for title, ents in _MAIN_PLOTS:
        present = [f"/signals/{e}" for e in ents
                   if e.split("/")[1] in groups.get(e.split("/")[0], ())]
        if present:
            plots.append(rrb.TimeSeriesView(origin="/signals", contents=present, name=title))
    plots.append(rrb.Tabs(*[rrb.TimeSeriesView(origin=f"/signals/{g}", name=g) for g in groups]))
    scene = rrb.Spatial3DView(
        origin="/", contents=["+ /ur10e/**", "+ /world/**"], name="scene",
        spatial_information=rrb.SpatialInformation(target_frame="world", show_axes=True),
        eye_controls=rrb.EyeControls3D(position=[1.3, -2.6, 1.3], look_target=[0.9, 0.0, 0.3],
                                       eye_up=[0.0, 0.0, 1.0]))
    return rrb.Blueprint(rrb.Horizontal(scene, rrb.Vertical(*plots), column_shares=[3, 2]),
                         collapse_panels=True)


def log_run(log: dict, scenario=None, *, path: str | Path | None = None, spawn: bool = False,
            name: str = "run", scene_every: int = SCENE_EVERY) -> dict:
    """Log a run's per-cycle ``log`` (``t`` + ``(n, k)`` entries) to ``path`` (``.rrd``) and/or
    a viewer started for it (``spawn``); ``scenario`` (a
    :class:`~cocarry.system.scenario.Scenario`, its ``to_dict()``, or ``None`` for the bare
    robot) gives the scene. Returns what was logged: ``path``, ``n_samples``, ``scene_every``,
    ``n_scene``, ``entities``, ``seconds`` (the logging's wall time)."""
    rr = require_rerun()
    if path is None and not spawn:
        raise CocarryError("log_run: give a file (path) or spawn=True")
    if scene_every < 1:
        raise CocarryError(f"scene_every: must be >= 1, got {scene_every}")
    log, n = _checked(log)
    from .plots import FIGURE_SIGNALS

    t0 = time.perf_counter()
    xml = _scene_xml(scenario)
    rec = rr.RecordingStream(application_id="cocarry", recording_id=None)
    groups = _signal_groups(log, FIGURE_SIGNALS)
    bp = _blueprint(rr, groups)
    path = None if path is None else Path(path)
    if spawn and shutil.which("rerun") is None:
        raise CocarryError(f"--rerun-spawn: the 'rerun' viewer is not on PATH ({INSTALL_HINT})")
    entities: list[str] = []
    if path is not None:
        from ..outputs import atomic_path

        # the one file this module writes: Rerun's file sink writes a temporary name in the
        # destination folder, renamed onto the recording's name when complete
        with atomic_path(path) as tmp:
            _send(rr, rec, rr.FileSink(str(tmp)), bp, name, xml, log, n, scene_every, groups,
                  entities, viewer=False)
        if spawn:
            _open_viewer(path)
    else:
        rr.spawn(connect=False)        # a viewer to stream to (no file)
        _send(rr, rec, rr.GrpcSink(), bp, name, xml, log, n, scene_every, groups, entities,
              viewer=True)
    idx = _scene_index(n, scene_every)
    return {"path": path, "n_samples": n, "scene_every": scene_every, "n_scene": len(idx),
            "entities": entities, "seconds": time.perf_counter() - t0}


def _send(rr, rec, sink, bp, name, xml, log, n, every, groups, entities, *, viewer: bool):
    from .metrics import derived_signals

    rec.set_sinks(sink, default_blueprint=bp)
    rec.send_recording_name(name)
    try:
        entities += _log_scene(rr, rec, xml, log, n, every)
        entities += _log_signals(rr, rec, log, groups, derived_signals(log))
        rec.flush(timeout_sec=30.0)
    except RuntimeError as exc:     # the SDK's gRPC / file errors
        raise CocarryError(f"Rerun: {str(exc).splitlines()[0]}"
                           + (" (did the viewer start? it needs a display)" if viewer
                              else "")) from None
    finally:
        rec.disconnect()


def _open_viewer(path: Path) -> None:
    """Start the Rerun viewer on a written recording (detached); a one-line error when it
    exits at once (e.g. no display)."""
    import subprocess

    p = subprocess.Popen(["rerun", str(path)], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         start_new_session=True)
    try:
        _, err = p.communicate(timeout=2.0)
    except subprocess.TimeoutExpired:
        return                        # running: the viewer has the recording
    last = (err or b"").decode(errors="replace").strip().splitlines()
    raise CocarryError(f"the Rerun viewer exited at once (status {p.returncode}"
                       + (f": {last[-1][:160]}" if last else "") + f"); the recording is in "
                       f"{path}: open it where a display is, with: rerun {path}")


def _scene_index(n: int, every: int) -> np.ndarray:
    idx = np.arange(0, n, every)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _signal_groups(log: dict, figures: dict) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    used = set()
    for fig, keys in figures.items():
        present = [k for k in keys if k in log]
        used.update(present)
        if present:
            groups[fig] = present
    other = [k for k in log if k != "t" and k not in used]
    if other:
        groups["other"] = other
    return groups


def _columns_of(key: str, k: int) -> list[str]:
    from ..core.log import COLUMNS
    from ..robot.rtde_loop import LOOP_LOG

    cols = COLUMNS.get(key) or LOOP_LOG.get(key)
    if cols is not None and len(cols) == k:
        return list(cols)
    return [key] if k == 1 else [f"{key}_{i}" for i in range(k)]


def _log_signals(rr, rec, log, groups, derived) -> list[str]:
    time_col = rr.TimeColumn(TIMELINE, duration=log["t"])
    entities = []
    extra = {"intention_vs_robot": {"tracking_error": derived.get("tracking_error")},
             "energy_tank": {"tcp_speed": derived.get("tcp_speed")}}
    for group, keys in groups.items():
        items = [(k, log[k], _columns_of(k, log[k].shape[1])) for k in keys]
        for k, v in extra.get(group, {}).items():
            if v is not None:
                items.append((k, v[:, None], [k]))
        for key, arr, cols in items:
            ent = f"/signals/{group}/{key}"
            rec.log(ent, rr.SeriesLines(names=cols), static=True)
            rec.send_columns(ent, indexes=[time_col], columns=rr.Scalars.columns(scalars=arr))
            entities.append(ent)
    return entities


def _log_scene(rr, rec, xml: str, log: dict, n: int, every: int) -> list[str]:
    from ..robot import ur10e_model as um
    from .figure import human_figure

    entities = []
    with tempfile.TemporaryDirectory(prefix="cocarry-mjcf-") as d:
        f = Path(d) / "scene.xml"
        f.write_text(xml)
        tree = rr.mjcf.MjcfTree.from_file_path(f)
        tree.log_to_recording(rec)
    idx = _scene_index(n, every)
    t = log["t"][idx]
    tc = rr.TimeColumn(TIMELINE, duration=t)
    if "q" in log:
        q = log["q"][idx]
        ok = np.all(np.isfinite(q), axis=1)
        for j, jn in enumerate(um.JOINT_NAMES):
            joint = tree.get_joint_by_name(jn)
            cols = joint.compute_transform_columns(q[ok, j], clamp=False)
            rec.send_columns(f"/tf/{jn}", indexes=[rr.TimeColumn(TIMELINE, duration=t[ok])],
                             columns=cols)
            entities.append(f"/tf/{jn}")
    world = rr.CoordinateFrame("world")

    def points(ent, pos, color, radius):
        ok = np.all(np.isfinite(pos), axis=1)
        if not ok.any():
            return
        rec.log(ent, world, rr.Points3D.from_fields(colors=[color], radii=[radius]),
                static=True)
        rec.send_columns(ent, indexes=[rr.TimeColumn(TIMELINE, duration=t[ok])],
                         columns=rr.Points3D.columns(positions=pos[ok]))
        entities.append(ent)

    def arrows(ent, origin, vec, color):
        ok = np.all(np.isfinite(origin), axis=1) & np.all(np.isfinite(vec), axis=1)
        if not ok.any():
            return
        rec.log(ent, world, rr.Arrows3D.from_fields(colors=[color]), static=True)
        rec.send_columns(ent, indexes=[rr.TimeColumn(TIMELINE, duration=t[ok])],
                         columns=rr.Arrows3D.columns(origins=origin[ok], vectors=vec[ok]))
        entities.append(ent)

    def pose(frame, ent, pos, quat, length):
        ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(quat), axis=1)
        if not ok.any():
            return
        rec.send_columns(f"/tf/{frame}", indexes=[rr.TimeColumn(TIMELINE, duration=t[ok])],
                         columns=rr.Transform3D.columns(
                             translation=pos[ok], quaternion=_xyzw(quat[ok]),
                             parent_frame=["world"] * int(ok.sum()),
                             child_frame=[frame] * int(ok.sum())))
        rec.log(ent, rr.CoordinateFrame(frame), rr.TransformAxes3D(axis_length=length),
                static=True)
        entities.append(ent)

    scale = force_scale(log)
    if "hand_intended" in log:
        path = log["hand_intended"]
        ok = np.all(np.isfinite(path), axis=1)
        if ok.any():
            rec.log("/world/human/intended_path", world,
                    rr.LineStrips3D([path[ok][:: max(1, every)]], colors=[(40, 170, 60)],
                                    radii=[0.003]), static=True)
            entities.append("/world/human/intended_path")
        points("/world/human/intended_hand", path[idx], (40, 200, 60), 0.02)
    if "hand" in log and np.all(np.isfinite(log["hand"])):
        fig = human_figure(log["hand"], log["t"])
        strips = fig.arm_strip()[idx]
        rec.log("/world/human/figure", world,
                rr.LineStrips3D.from_fields(colors=[(200, 140, 110)], radii=[0.035]), static=True)
        rec.send_columns("/world/human/figure", indexes=[tc],
                         columns=rr.LineStrips3D.columns(strips=strips))
        entities.append("/world/human/figure")
        points("/world/human/head", fig.head[idx], (230, 180, 150), 0.09)
        points("/world/human/hand", log["hand"][idx], (240, 190, 160), 0.045)
        if "human_force" in log:
            arrows("/world/forces/human", log["hand"][idx], scale * log["human_force"][idx],
                   (220, 40, 40))
    if "tcp" in log:
        if "force" in log:
            arrows("/world/forces/measured", log["tcp"][idx], scale * log["force"][idx, :3],
                   (40, 90, 220))
        if "x_hat" in log:
            arrows("/world/prediction/ahead", log["tcp"][idx],
                   log["x_hat"][idx] - log["tcp"][idx], (250, 150, 20))
        if "tcp_quat" in log:
            pose("tcp_actual", "/world/tcp/actual", log["tcp"][idx], log["tcp_quat"][idx], 0.12)
    if "p_c" in log and "q_c" in log:
        pose("tcp_compliant", "/world/tcp/compliant", log["p_c"][idx], log["q_c"][idx], 0.08)
    if "p_d" in log:
        points("/world/tcp/desired", log["p_d"][idx], (30, 160, 30), 0.015)
    rec.log("/world/notes", rr.TextDocument(
        f"Forces drawn {scale:.4g} m/N (red: the human's at the hand, blue: the robot's measured "
        f"at the TCP). Orange: TCP -> predicted position. Green: the human's intended hand path. "
        f"3-D scene every {every} samples; /signals at every sample."), static=True)
    return entities


def record_run(target: RerunTarget | None, log: dict, scenario=None, *, name: str = "run",
               folder=None, echo=print) -> dict | None:
    """:func:`log_run` to ``target`` (nothing when ``None``) and print one line saying where
    the recording went; returns :func:`log_run`'s summary. ``folder``: the command's entered
    :class:`cocarry.outputs.RunFolder`; a recording inside it is listed in its ``run.json``."""
    if target is None:
        return None
    path = target.path
    if folder is not None and path is not None and \
            path.resolve().parent == Path(folder.path).resolve():
        path = folder.file(path.name)
    info = log_run(log, scenario, path=path, spawn=target.spawn, name=name)
    where = [str(info["path"])] if info["path"] is not None else []
    if target.spawn:
        where.append("the Rerun viewer")
    echo(f"  rerun recording -> {' and '.join(where)} ({info['n_samples']} samples, scene every "
         f"{info['scene_every']}, {len(info['entities'])} entities, "
         f"{1000 * info['seconds']:.0f} ms)")
    return info
