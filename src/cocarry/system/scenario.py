"""Co-carrying scenarios: a documented, validated TOML schema.

A scenario says everything a run needs: the human's intended path (a thesis preset or waypoints),
the human's impedance (and its changes over time), the carried object, the sensor, the intention
predictor and impedance estimator (by name, with their settings), the admittance parameters, the
energy tank, the safety limits, the duration and the seed.

Every key is declared once in :data:`SCHEMA` (type, default, unit, meaning);
:func:`load_scenario` rejects unknown keys, wrong types and out-of-range values with a
:class:`~cocarry.errors.CocarryError` that names the file, the table and the key.
``docs/system.md`` lists the keys (:func:`schema_markdown` prints the same tables).

Python's standard ``tomllib`` parses the files; the schema check is hand-written because it is
small and its messages must name the scenario's own keys (a generic JSON-schema library would need
a new dependency and gives less readable errors).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CocarryError

__all__ = [
    "SCHEMA",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
    "schema_markdown",
]


# --------------------------------------------------------------------------- field kinds
@dataclass(frozen=True)
class Key:
    """One scenario key: its kind, default, unit and meaning."""

    kind: str  # number | number+ | number0+ | int0+ | bool | str | choice | vec3+ | vec3 | ...
    default: Any
    doc: str
    unit: str = ""
    choices: tuple[str, ...] = ()
    max: float | None = None
    """upper bound of a number (inclusive): beyond it a run is absurd (``why`` says how)"""
    why: str = ""


def _num(v, where):
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise CocarryError(f"{where}: expected a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise CocarryError(f"{where}: must be finite, got {v!r}")
    return v


def _vec(v, where, n, *, positive=False, allow_zero=True):
    if isinstance(v, int | float) and not isinstance(v, bool):
        vals = [_num(v, where)] * n
    elif isinstance(v, list) and len(v) == n:
        vals = [_num(x, f"{where}[{i}]") for i, x in enumerate(v)]
    else:
        raise CocarryError(f"{where}: expected a number or a list of {n} numbers, got {v!r}")
    if positive:
        for x in vals:
            if x < 0 or (x == 0 and not allow_zero):
                bound = ">= 0" if allow_zero else "> 0"
                raise CocarryError(f"{where}: must be {bound}, got {v!r}")
    return vals


def _check(key: Key, v, where):
    x = _check_kind(key, v, where)
    if key.max is not None and isinstance(x, int | float) and not isinstance(x, bool) \
            and x > key.max:
        raise CocarryError(f"{where}: must be <= {_g(key.max)} ({key.why}), got {v!r}")
    return x


def _check_kind(key: Key, v, where):
    k = key.kind
    if k == "number":
        return _num(v, where)
    if k in ("number+", "number0+"):
        x = _num(v, where)
        if x < 0 or (x == 0 and k == "number+"):
            raise CocarryError(f"{where}: must be {'> 0' if k == 'number+' else '>= 0'}, got {v!r}")
        return x
    if k == "int0+":
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise CocarryError(f"{where}: expected a non-negative integer, got {v!r}")
        return int(v)
    if k == "int+":
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise CocarryError(f"{where}: expected a positive integer, got {v!r}")
        return int(v)
    if k == "bool":
        if not isinstance(v, bool):
            raise CocarryError(f"{where}: expected true or false, got {v!r}")
        return v
    if k == "str":
        if not isinstance(v, str):
            raise CocarryError(f"{where}: expected a string, got {v!r}")
        return v
    if k == "choice":
        if not isinstance(v, str) or v not in key.choices:
            raise CocarryError(f"{where}: expected one of {list(key.choices)}, got {v!r}")
        return v
    if k == "vec3":
        return _vec(v, where, 3)
    if k == "vec3+":
        return _vec(v, where, 3, positive=True, allow_zero=False)
    if k == "vec3_0+":
        return _vec(v, where, 3, positive=True)
    if k == "quat":
        q = _vec(v, where, 4)
        nrm = math.sqrt(sum(x * x for x in q))
        if nrm < 1e-9:
            raise CocarryError(f"{where}: quaternion has zero norm")
        return [x / nrm for x in q]
    if k == "table":
        if not isinstance(v, dict):
            raise CocarryError(f"{where}: expected a table of settings, got {v!r}")
        return copy.deepcopy(v)
    if k == "points":
        if not isinstance(v, list) or len(v) < 2:
            raise CocarryError(f"{where}: expected a list of at least 2 [x, y, z] points")
        return [_vec(p, f"{where}[{i}]", 3) for i, p in enumerate(v)]
    if k == "interval":
        if not isinstance(v, list) or len(v) != 2:
            raise CocarryError(f"{where}: expected [t0, t1], got {v!r}")
        a, b = _num(v[0], f"{where}[0]"), _num(v[1], f"{where}[1]")
        if a < 0 or b <= a:
            raise CocarryError(f"{where}: need 0 <= t0 < t1, got {v!r}")
        return [a, b]
    if k == "times":
        if not isinstance(v, list) or len(v) < 2:
            raise CocarryError(f"{where}: expected a list of at least 2 times")
        ts = [_num(x, f"{where}[{i}]") for i, x in enumerate(v)]
        if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
            raise CocarryError(f"{where}: times must be strictly increasing, got {ts}")
        return ts
    if k == "bias":
        if not isinstance(v, list):
            raise CocarryError(f"{where}: expected an array of tables [[sensor.bias]] with t "
                               "and force")
        out = []
        for i, item in enumerate(v):
            w = f"{where}[{i}]"
            if not isinstance(item, dict) or set(item) != {"t", "force"}:
                raise CocarryError(f"{w}: expected a table with exactly t (s) and force "
                                   "([fx, fy, fz], N, base frame)")
            out.append({"t": _check(Key("number0+", 0, ""), item["t"], f"{w}.t"),
                        "force": _vec(item["force"], f"{w}.force", 3)})
            if max(abs(x) for x in out[-1]["force"]) > 1e4:
                raise CocarryError(f"{w}.force: |force| must be <= 1e4 N")
        return sorted(out, key=lambda c: c["t"])
    if k == "changes":
        if not isinstance(v, list):
            raise CocarryError(f"{where}: expected an array of tables [[human.changes]]")
        out = []
        for i, item in enumerate(v):
            w = f"{where}[{i}]"
            if not isinstance(item, dict):
                raise CocarryError(f"{w}: expected a table with t and mass/damping/stiffness")
            unknown = set(item) - {"t", "mass", "damping", "stiffness"}
            if unknown:
                raise CocarryError(f"{w}: unknown key {sorted(unknown)[0]!r} "
                                   "(allowed: t, mass, damping, stiffness)")
            if "t" not in item:
                raise CocarryError(f"{w}: missing key 't' (time of the change, s)")
            ch = {"t": _check(Key("number0+", 0, ""), item["t"], f"{w}.t")}
            for name in ("mass", "damping", "stiffness"):
                if name in item:
                    ch[name] = _vec(item[name], f"{w}.{name}", 3, positive=True,
                                    allow_zero=name != "mass")
            out.append(ch)
        return sorted(out, key=lambda c: c["t"])
    raise AssertionError(f"unknown key kind {k}")  # pragma: no cover - schema bug


# --------------------------------------------------------------------------- the schema
MAX_DURATION = 600.0
"""Longest run [s] (the per-cycle log, 75 signals, is kept in memory: 180 MB at 500 Hz)."""
MAX_CYCLES = 300_000
"""Most control cycles of one run (600 s at 500 Hz)."""
MIN_CYCLES = 10
"""Fewest control cycles of one run (fewer measure nothing: the filters have not started)."""
MAX_PATH_EXTENT = 10.0
"""Largest distance [m] of a waypoint (times ``scale``) from the path's first point."""

TOP: dict[str, Key] = {
    "name": Key("str", "scenario", "short name used in run folders and tables"),
    "description": Key("str", "", "one line shown in the run summary"),
    "duration": Key("number0+", 0.0, "simulated time; 0 = trajectory end + trajectory.settle",
                    "s", max=600.0, why="the per-cycle log of a run is kept in memory"),
    "seed": Key("int0+", 0, "seed of the sensor noise (runs are deterministic for a seed)"),
    "dt": Key("number+", 0.002, "control period (500 Hz); the physics runs at dt/substeps", "s"),
}

SCHEMA: dict[str, dict[str, Key]] = {
    "trajectory": {
        "preset": Key("str", "mjt1", "thesis trajectory mjt1..mjt4 (Table 3.1); ignored when "
                      "waypoints are given"),
        "waypoints": Key("points", None, "the human's intended hand path: list of [x, y, z] "
                         "(offsets; the first is mapped to the hand's start)", "m"),
        "times": Key("times", None, "arrival time of each waypoint (needs waypoints)", "s"),
        "recording": Key("str", None, "a recorded hand/TCP path (CSV) as the human's intended "
                         "motion: its positions' offsets from the first sample, resampled "
                         "(RecordedPath: Gaussian-smoothed linear interpolant); replaces preset "
                         "and waypoints; a relative path is relative to the scenario file's "
                         "folder"),
        "format": Key("choice", "auto", "the recording's format: project (t column), thesis "
                      "(physical_traj_*.csv, no timestamps) or auto (by header)",
                      choices=("auto", "project", "thesis")),
        "rate": Key("number+", None, "sample rate of a recording without timestamps (thesis "
                    "format; the thesis files: about 50, docs/data.md)", "Hz"),
        "trim": Key("interval", None, "[t0, t1]: keep the recording's samples from t0 to t1 "
                    "(its own clock: k / rate, or the t column)", "s"),
        "smoothing": Key("number+", 0.04, "σ of the Gaussian that smooths a recording "
                         "(docs/real_paths.md)", "s"),
        "scale": Key("number+", 1.0, "scale of the path about its first point (mjt3's 2 m "
                     "triangle does not fit the UR10e's reach at scale 1)", max=10.0,
                     why="ten times a thesis path is far beyond the UR10e's 1.3 m reach"),
        "start_delay": Key("number0+", 0.5, "rest before the motion starts", "s", max=600.0,
                           why="the longest run"),
        "settle": Key("number0+", 1.5, "rest after the motion (default duration = end + settle)",
                      "s", max=600.0, why="the longest run"),
    },
    "human": {
        "mass": Key("vec3+", [2.0, 2.0, 2.0], "hand/arm mass per base axis", "kg"),
        "damping": Key("vec3_0+", [40.0, 40.0, 40.0], "arm damping per base axis", "N·s/m"),
        "stiffness": Key("vec3_0+", [400.0, 400.0, 400.0], "arm stiffness about the intended "
                         "path, per base axis", "N/m"),
        "changes": Key("changes", [], "[[human.changes]] tables: t plus any of mass, damping, "
                       "stiffness, applied from time t on"),
    },
    "object": {
        "kind": Key("choice", "bar", "carried object: bar (cylinder), box, or massless (the "
                    "thesis' assumption: a massless rigid link)", choices=("bar", "box",
                                                                           "massless")),
        "length": Key("number+", 1.0, "distance from the robot's grip (TCP) to the human's grip, "
                      "along the tool z axis", "m"),
        "mass": Key("number0+", 3.0, "object mass (ignored for massless)", "kg"),
        "radius": Key("number+", 0.02, "bar radius / half the box's width and height", "m"),
        "compensate": Key("bool", True, "subtract the object's weight (and its torque about the "
                          "TCP) from the measured wrench, like the UR's payload setting"),
        "compensate_inertia": Key("choice", "none", "also remove the object's inertial force "
                                  "m·a, with the TCP acceleration commanded by the admittance, "
                                  "measured (twice differentiated TCP position), or expected by "
                                  "the predictor",
                                  choices=("none", "commanded", "measured", "predicted")),
    },
    "sensor": {
        "noise": Key("bool", True, "add the UR10e's measured force noise (SensorNoise)"),
        "noise_std": Key("vec3_0+", [0.35, 0.22, 0.20], "force noise std per axis", "N"),
        "torque_noise_std": Key("number0+", 0.02, "torque noise std per axis", "N·m"),
        "filter_cutoff": Key("number0+", 20.0, "first-order low-pass on the wrench (0 = off)",
                             "Hz"),
        "deadband": Key("number0+", 0.0, "force magnitude below which the wrench is zeroed",
                        "N"),
        "bias": Key("bias", [], "[[sensor.bias]] tables: t plus force = [fx, fy, fz], an offset "
                    "of the F/T sensor added from time t on (drift, a pulled cable: what the "
                    "guard must catch)", "s, N"),
    },
    "guard": {
        "enabled": Key("bool", True, "stop the run when the F/T sensor's offset changed (an "
                       "offset step at rest; with creep, also a steady force creeping the "
                       "robot)"),
        "step_force": Key("number+", 3.0, "change of the compensated force within step_window "
                          "that counts as an offset step when the TCP is at rest", "N"),
        "step_window": Key("number+", 0.02, "window of the step test (a hand's force rises over "
                           "~0.1 s; a sensor step within one sample)", "s", max=1.0,
                           why="a hand's push is a step in a longer window; the window is a "
                           "history buffer of step_window/dt samples"),
        "rest_speed": Key("number+", 0.03, "TCP speed below which the robot is at rest (a hand "
                          "holding still lets the robot creep a little: a bar pivots about the "
                          "hand)", "m/s"),
        "rest_time": Key("number0+", 0.3, "how long the TCP must have been at rest before a "
                         "step counts", "s"),
        "creep": Key("bool", False, "also stop on a steady force that keeps moving the robot "
                     "(a slowly drifting offset with a slack hand); off by default: a hand "
                     "carrying at a steady pace through a damper gives the same signal (it "
                     "stopped fixed-damping runs of mjt3/mjt4 after 1.5 s)"),
        "creep_time": Key("number+", 1.5, "how long a steady force may move the robot", "s"),
        "calm_acceleration": Key("number+", 1.0, "acceleration the admittance may command "
                                 "before the step test's window without voiding it (the robot's "
                                 "own acceleration puts the object's inertia into the force)",
                                 "m/s²"),
        "creep_speed": Key("number+", 0.03, "TCP speed above which the robot creeps", "m/s"),

        "steady_force": Key("number+", 0.3, "mean deviation of the force from its 0.2 s average "
                            "below which it is steady (a sensor offset; a hand's force varies)",
                            "N"),
        "min_force": Key("number+", 2.0, "force magnitude below which a steady force is not "
                         "counted", "N"),
    },
    "predictor": {
        "name": Key("str", "none", "intention predictor from cocarry.intention (e.g. "
                    "arx-thesis, arx, arx-online, minjerk, direct, mix, hold, cv), one of the "
                    "system's "
                    "minjerk-rates / human-inverse / oracle / oracle-freehand (ground truth) "
                    "(cocarry.system.components), none, or your own: a registered name, an "
                    "entry point of cocarry.predictors or module:attribute (docs/api.md)"),
        "horizon": Key("int0+", 50, "prediction length in samples (thesis: 50)", "samples",
                       max=5000, why="10 s at 500 Hz: longer than any reach of the thesis's "
                       "data set (1-7 s per segment); predictors keep buffers of this length"),
        "settings": Key("table", {}, "keyword settings passed to make_predictor"),
        "guard": Key("bool", False, "the cv fallback of arx / arx-online / minjerk(-rates) "
                     "(on by default offline; off here: in closed loop cv extrapolates the "
                     "robot's own motion, and on human-stiffens the fallback raised the rms "
                     "force 0.92 -> 2.56 N, docs/intention.md)"),
        "model": Key("str", "", "direct / mix: the model file (cocarry train-predictor; relative "
                     "to the scenario file's folder); empty = the shipped default (500 Hz, "
                     "trained on simulated humans)"),
        "max_lead": Key("number+", 0.05, "safety clamp on the predicted displacement |x̂ − x| "
                        "(a refit on noise must not yank the robot)", "m"),
        "use": Key("choice", "velocity", "how the prediction sets p_d: velocity (p_d moves with "
                    "the predicted velocity, the default), position (p_d = x̂, the thesis; runs "
                    "away in closed loop, docs/system.md) or rates (p_d moves with the "
                    "predictor's own current velocity estimate; minjerk-rates)",
                    choices=("velocity", "position", "rates")),
        "leak": Key("number0+", 2.0, "rate at which p_d relaxes towards the compliant position "
                    "(so the spring K holds no steady force once the motion is over; 0 = off)",
                    "1/s"),
        "gain": Key("number0+", 1.0, "share of the predicted velocity (x̂ − x)/(horizon·dt) "
                    "that moves the desired position p_d (0..1; see docs/system.md for why p_d "
                    "is not set to x̂ itself)"),
    },
    "estimator": {
        "name": Key("str", "constant", "impedance estimator from cocarry.impedance (e.g. "
                    "variable-damping), constant (the admittance values below), or your own: a "
                    "registered name, an entry point of cocarry.estimators or module:attribute "
                    "(docs/api.md)"),
        "settings": Key("table", {}, "keyword settings passed to make_estimator"),
        "use_mass": Key("bool", False, "take the estimate's mass as the admittance mass "
                        "(default: keep admittance.mass, as the thesis did)"),
        "use_stiffness": Key("bool", True, "take the estimate's stiffness as the admittance "
                             "stiffness"),
    },
    "admittance": {
        "mass": Key("vec3+", [3.0, 3.0, 3.0], "virtual mass M_p (thesis eq. 4.6)", "kg"),
        "damping": Key("vec3_0+", [13.4164, 13.4164, 13.4164], "virtual damping D_p", "N·s/m"),
        "stiffness": Key("vec3_0+", [15.0, 15.0, 15.0], "virtual stiffness K_p about the desired "
                         "position (the predictor's output)", "N/m"),
        "rot_mass": Key("vec3+", [1.5, 1.5, 1.5], "rotational inertia M_o", "kg·m²"),
        "rot_damping": Key("vec3_0+", [6.4807, 6.4807, 6.4807], "rotational damping D_o",
                           "N·m·s/rad"),
        "rot_stiffness": Key("vec3_0+", [7.0, 7.0, 7.0], "rotational stiffness K_o", "N·m/rad"),
    },
    "tank": {
        "enabled": Key("bool", True, "passivity energy tank of the admittance (cocarry.control."
                       "EnergyTank): pays for non-passive parameter changes and negative damping"),
        "initial": Key("number0+", 5.0, "initial tank energy", "J"),
        "max": Key("number+", 20.0, "tank capacity", "J"),
        "min": Key("number0+", 0.05, "energy below which the tank falls back to passive "
                   "parameters", "J"),
    },
    "limits": {
        "max_tcp_speed": Key("number+", 0.5, "TCP speed limit (of the measured TCP speed: the "
                             "command is limited with speed_margin)", "m/s"),
        "max_tcp_acc": Key("number+", 5.0, "TCP acceleration limit on the commanded pose",
                           "m/s²"),
        "speed_margin": Key("number0+", 0.05, "the commanded TCP speed is limited to "
                            "max_tcp_speed × (1 − speed_margin): the margin the tracking lag "
                            "needs for the *measured* speed to stay within max_tcp_speed"),
        "max_force": Key("number+", 100.0, "compensated force above which the run faults "
                         "(and the admittance holds); default = the UR10e sensor range", "N"),
        "workspace_radius": Key("number+", 1.2, "reach limit around the shoulder: a stiffening "
                                "spring from 0.15 m inside it, hard clamp at it (thesis Fig. 7.1)",
                                "m"),
        "min_radius": Key("number0+", 0.25, "TCP closer than this to the base z axis faults "
                          "the run (wrist singularity)", "m"),
    },
    "robot": {
        "home": Key("vec3", [0.6, 0.0, 0.45], "centre of the motion: the TCP starts where the "
                    "human's path, shifted by the bar, has its bounding-box centre here", "m"),
        "home_quat": Key("quat", [0.5, 0.5, 0.5, 0.5], "TCP start orientation [w,x,y,z]; the "
                         "default points the tool z axis (the object) along base +x"),
        "substeps": Key("int+", 4, "physics steps per control period", max=100,
                        why="a 20 µs physics step at 500 Hz; the run's time grows with it and "
                        "the default 4 is already stable"),
        "acceleration_feedforward": Key("bool", False, "feed the IK target's joint acceleration "
                                        "through the bare arm's inertia M(q) into the joint "
                                        "servo (tighter tracking of a light admittance)"),
        "pd_gain_scale": Key("number+", 1.0, "multiplies the joint PD gains: Kp by s², Kd by "
                             "s (bandwidth × s; keep s ≤ 2 for the physics step's margin)"),
    },
}


# --------------------------------------------------------------------------- the scenario
@dataclass
class Scenario:
    """A validated scenario: ``data[table][key]`` with every default filled in."""

    data: dict
    source: str = "<dict>"
    _recorded: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __getitem__(self, table: str) -> dict:
        return self.data[table]

    @property
    def name(self) -> str:
        return self.data["name"]

    @property
    def dt(self) -> float:
        return self.data["dt"]

    @property
    def seed(self) -> int:
        return self.data["seed"]

    def intended_path(self):
        """The human's intended hand motion as offsets (first point at the origin, base frame,
        times starting at 0): a minimum-jerk trajectory for a preset or waypoints, a
        :class:`~cocarry.trajectories.recorded.RecordedPath` for a ``recording`` (read once per
        scenario and cached). Both have ``evaluate(t, order)`` and ``times``."""
        from ..trajectories import MinimumJerkTrajectory, preset

        tr = self.data["trajectory"]
        if tr["recording"] is not None:
            return self._recording()
        if tr["waypoints"] is not None:
            pts = np.asarray(tr["waypoints"], float)
            times = np.asarray(tr["times"], float)
        else:
            mj = preset(tr["preset"])
            pts, times = np.asarray(mj.waypoints, float), np.asarray(mj.times, float)
        pts = (pts - pts[0]) * tr["scale"]
        return MinimumJerkTrajectory(pts, times - times[0])

    def _recording(self):
        from ..trajectories.recorded import load_recorded_path

        tr = self.data["trajectory"]
        key = tuple(repr(tr[k]) for k in ("recording", "format", "rate", "trim", "scale",
                                          "smoothing"))
        if self._recorded is None or self._recorded[0] != key:
            path = load_recorded_path(tr["recording"], tr["format"], tr["rate"], tr["trim"],
                                      tr["scale"], tr["smoothing"])
            self._recorded = (key, path)
        return self._recorded[1]

    def start_position(self) -> np.ndarray:
        """The TCP's start position [m]: ``robot.home`` minus the centre of the path's bounding
        box (the human's hand moves by the same offsets as the TCP while the bar keeps its
        orientation), so every path is centred in the arm's workspace."""
        path = self.intended_path()
        pts = path.evaluate(np.linspace(0.0, float(path.times[-1]), 400))
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        return np.asarray(self.data["robot"]["home"], float) - centre

    @property
    def motion_end(self) -> float:
        """Time at which the human's intended motion ends [s]."""
        tr = self.data["trajectory"]
        traj = self.intended_path()
        return tr["start_delay"] + float(traj.times[-1])

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        d = self.data["duration"]
        return d if d > 0 else self.motion_end + self.data["trajectory"]["settle"]

    def replace(self, **tables) -> Scenario:
        """A copy with some tables' keys changed, e.g. ``replace(predictor={"name": "none"})``,
        validated again. A new component ``name`` (``[predictor]``, ``[estimator]``) resets
        that table's ``settings`` (the old component's settings rarely fit the new one) unless
        ``settings`` are given too; top-level keys are values (``replace(name="mine")``)."""
        raw = self.to_dict()          # validated values, unset optional keys (None) dropped
        for table, changes in tables.items():
            if table in TOP:
                raw[table] = changes
                continue
            old = raw.setdefault(table, {})
            if table in _COMPONENTS and isinstance(changes, dict) and "name" in changes \
                    and changes["name"] != old.get("name") and "settings" not in changes:
                old["settings"] = {}
            old.update(copy.deepcopy(changes))
        return scenario_from_dict(raw, source=self.source)

    def to_dict(self) -> dict:
        """A plain, JSON-serialisable copy (``None`` values dropped)."""
        def clean(d):
            return {k: clean(v) if isinstance(v, dict) else v for k, v in d.items()
                    if v is not None}
        return clean(copy.deepcopy(self.data))


_COMPONENTS = ("predictor", "estimator")
"""Tables whose ``settings`` belong to their ``name`` (:meth:`Scenario.replace`)."""


def scenario_from_dict(raw: dict, source: str = "<dict>",
                       check_components: bool = True) -> Scenario:
    """Validate a parsed scenario (the TOML's tables as a dict) and fill in the defaults.

    ``check_components`` also checks that the predictor and estimator names exist and accept
    their settings, by building them once.
    """
    if not isinstance(raw, dict):
        raise CocarryError(f"{source}: a scenario must be a table of tables")
    data: dict = {}
    for key, spec in TOP.items():
        data[key] = _check(spec, raw[key], f"{source}: {key}") if key in raw else spec.default
    for key, val in raw.items():
        if key in TOP:
            continue
        if key not in SCHEMA:
            raise CocarryError(f"{source}: unknown key {key!r} (allowed top-level keys and "
                               f"tables: {', '.join(list(TOP) + list(SCHEMA))})")
        if not isinstance(val, dict):
            raise CocarryError(f"{source}: [{key}] must be a table, got {val!r}")
    for table, keys in SCHEMA.items():
        given = raw.get(table, {})
        for key in given:
            if key not in keys:
                raise CocarryError(f"{source}: unknown key {key!r} in [{table}] "
                                   f"(allowed: {', '.join(keys)})")
        data[table] = {
            key: (_check(spec, given[key], f"{source}: {table}.{key}") if key in given
                  else copy.deepcopy(spec.default))
            for key, spec in keys.items()
        }
    _cross_checks(data, source)
    scen = Scenario(data=data, source=source)
    _check_path(scen)
    if check_components:
        _check_components(scen)
    return scen


def _cross_checks(d: dict, source: str) -> None:
    tr = d["trajectory"]
    if tr["recording"] is not None:
        if tr["waypoints"] is not None or tr["times"] is not None:
            raise CocarryError(f"{source}: trajectory.recording and trajectory.waypoints/times "
                               "exclude each other (give one intended path)")
        if not tr["recording"].strip():
            raise CocarryError(f"{source}: trajectory.recording: empty file name")
    elif tr["rate"] is not None or tr["trim"] is not None:
        raise CocarryError(f"{source}: trajectory.rate and trajectory.trim apply to a recording, "
                           "but trajectory.recording is not set")
    if (tr["waypoints"] is None) != (tr["times"] is None):
        raise CocarryError(f"{source}: trajectory.waypoints and trajectory.times go together")
    if tr["waypoints"] is not None:
        if len(tr["waypoints"]) != len(tr["times"]):
            raise CocarryError(f"{source}: trajectory.waypoints has {len(tr['waypoints'])} "
                               f"points but trajectory.times has {len(tr['times'])}")
    elif tr["recording"] is None:
        from ..trajectories import preset_names

        if tr["preset"].lower() not in preset_names():
            raise CocarryError(f"{source}: trajectory.preset: unknown preset {tr['preset']!r} "
                               f"(choose from {preset_names()})")
        tr["preset"] = tr["preset"].lower()
    if d["dt"] > 0.02:
        raise CocarryError(f"{source}: dt: {d['dt']} s is too coarse for the 500 Hz loop "
                           "(must be <= 0.02)")
    if d["object"]["kind"] != "massless" and d["object"]["mass"] <= 0:
        raise CocarryError(f"{source}: object.mass: must be > 0 for a {d['object']['kind']} "
                           f"(use kind = \"massless\" for the thesis' massless object)")
    if d["tank"]["min"] >= d["tank"]["max"] or d["tank"]["initial"] > d["tank"]["max"]:
        raise CocarryError(f"{source}: tank: need min < max and initial <= max, got "
                           f"min={d['tank']['min']}, initial={d['tank']['initial']}, "
                           f"max={d['tank']['max']}")
    if d["limits"]["min_radius"] >= d["limits"]["workspace_radius"]:
        raise CocarryError(f"{source}: limits.min_radius must be < limits.workspace_radius")
    if d["limits"]["workspace_radius"] <= 0.15:
        # the reach spring starts 0.15 m inside the radius (SafetyLimits.reach_start)
        raise CocarryError(f"{source}: limits.workspace_radius must be > 0.15 m, got "
                           f"{d['limits']['workspace_radius']}")
    for key, cap in (("max_force", 1e6), ("max_tcp_speed", 10.0), ("max_tcp_acc", 1e3)):
        if d["limits"][key] > cap:      # beyond any robot; squares of larger values overflow
            raise CocarryError(f"{source}: limits.{key}: must be <= {cap:g}, got "
                               f"{d['limits'][key]}")
    if d["dt"] < 0.0005:
        raise CocarryError(f"{source}: dt: {d['dt']} s is finer than the 0.0005 s allowed (the "
                           "UR10e's RTDE runs at 500 Hz; a finer period only multiplies the "
                           "cycles)")
    if tr["waypoints"] is not None:
        extent = max(abs(x - p0) for pt in tr["waypoints"] for x, p0 in
                     zip(pt, tr["waypoints"][0], strict=True)) * tr["scale"]
        if extent > MAX_PATH_EXTENT:
            raise CocarryError(f"{source}: trajectory.waypoints: the path reaches {extent:.3g} m "
                               f"from its first point (x scale); at most {MAX_PATH_EXTENT:g} m "
                               "(the UR10e reaches 1.3 m)")
        motion = tr["times"][-1] - tr["times"][0]
    else:
        from ..trajectories import preset

        mj = preset(tr["preset"])
        motion = float(mj.times[-1] - mj.times[0])
    duration = d["duration"] or tr["start_delay"] + motion + tr["settle"]
    if duration > MAX_DURATION:
        raise CocarryError(f"{source}: the run would last {duration:.6g} s "
                           + ("(duration)" if d["duration"] else
                              "(trajectory.start_delay + the motion + trajectory.settle)")
                           + f"; at most {MAX_DURATION:g} s (the per-cycle log is kept in "
                           "memory)")
    cycles = duration / d["dt"]
    if cycles > MAX_CYCLES:
        raise CocarryError(f"{source}: {duration:.6g} s at dt = {d['dt']:g} s is "
                           f"{cycles:.3g} cycles; at most {MAX_CYCLES} (600 s at 500 Hz: the "
                           "per-cycle log is kept in memory)")
    if cycles < MIN_CYCLES:
        raise CocarryError(f"{source}: duration: {duration:.6g} s is fewer than {MIN_CYCLES} "
                           f"control periods of {d['dt']:g} s: nothing to measure")
    if d["predictor"]["horizon"] * d["dt"] > 10.0:
        raise CocarryError(f"{source}: predictor.horizon: {d['predictor']['horizon']} samples "
                           f"at dt = {d['dt']:g} s is more than 10 s ahead")
    if d["object"]["compensate_inertia"] == "predicted" and d["predictor"]["name"] == "none":
        raise CocarryError(f"{source}: object.compensate_inertia = \"predicted\" needs a "
                           "predictor (predictor.name is \"none\")")
    if d["limits"]["speed_margin"] >= 0.5:
        raise CocarryError(f"{source}: limits.speed_margin: must be < 0.5, got "
                           f"{d['limits']['speed_margin']}")
    if d["predictor"]["gain"] > 1.0:
        raise CocarryError(f"{source}: predictor.gain: must be in [0, 1], got "
                           f"{d['predictor']['gain']}")


def _check_path(scen: Scenario) -> None:
    """Read a recording (its errors named with the key) and check that the TCP's intended path
    stays within the UR10e's reach (``limits.workspace_radius`` about the shoulder) and outside
    ``limits.min_radius`` of the base axis."""
    from ..robot.ur10e_model import DH_D

    src, tr, lim = scen.source, scen["trajectory"], scen["limits"]
    if tr["recording"] is not None:
        try:
            scen.intended_path()
        except CocarryError as exc:
            raise CocarryError(f"{src}: trajectory.recording: {exc}") from None
    path = scen.intended_path()
    T = float(path.times[-1])
    t = np.linspace(0.0, T, max(2, int(np.ceil(T / 0.01)) + 1))
    p = scen.start_position() + path.evaluate(t)
    r = np.linalg.norm(p - np.array([0.0, 0.0, DH_D[0]]), axis=1)
    rho = np.hypot(p[:, 0], p[:, 1])
    what = "the recording" if tr["recording"] is not None else "the intended path"
    if r.max() > lim["workspace_radius"]:
        i = int(np.argmax(r))
        raise CocarryError(f"{src}: {what} leaves the UR10e's reach: the TCP would be "
                           f"{r[i]:.2f} m from the shoulder at {t[i]:.2f} s of the path "
                           f"(limits.workspace_radius = {lim['workspace_radius']:g} m); make it "
                           "smaller with trajectory.scale or move robot.home")
    if rho.min() < lim["min_radius"]:
        i = int(np.argmin(rho))
        raise CocarryError(f"{src}: {what} passes {rho[i]:.2f} m from the robot's base axis at "
                           f"{t[i]:.2f} s of the path (limits.min_radius = "
                           f"{lim['min_radius']:g} m); make it smaller with trajectory.scale or "
                           "move robot.home")


def _check_components(scen: Scenario) -> None:
    from .components import make_estimator_or_constant, make_predictor_or_none

    src = scen.source
    p = scen["predictor"]
    try:
        make_predictor_or_none(p["name"], p["horizon"], scen.dt, p["settings"], scenario=scen)
    except CocarryError as exc:
        raise CocarryError(f"{src}: [predictor]: {exc}") from None
    e = scen["estimator"]
    try:
        make_estimator_or_constant(e["name"], scen.dt, e["settings"])
    except CocarryError as exc:
        raise CocarryError(f"{src}: [estimator]: {exc}") from None


def load_scenario(path: str | Path, check_components: bool = True) -> Scenario:
    """Read and validate a scenario TOML file (see :data:`SCHEMA` and ``docs/system.md``)."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such scenario file: {p}")
    if p.is_dir():
        raise IsADirectoryError(f"expected a scenario .toml file, got a directory: {p}")
    try:
        # utf-8-sig: a byte-order mark (Windows editors write one) is not part of the TOML
        raw = tomllib.loads(p.read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise CocarryError(f"{p}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise CocarryError(f"{p}: not a UTF-8 text file") from None
    except RecursionError:
        raise CocarryError(f"{p}: not valid TOML (arrays or tables nested too deeply)") from None
    if not raw:
        raise CocarryError(f"{p}: the scenario file sets nothing (empty); write at least its "
                           "name, or use a shipped scenario (docs/system.md)")
    rec = raw.get("trajectory", {}).get("recording") if isinstance(raw.get("trajectory"),
                                                                    dict) else None
    if isinstance(rec, str) and rec.strip() and not Path(rec).expanduser().is_absolute():
        # a relative recording is relative to the scenario file's folder
        raw["trajectory"]["recording"] = str((p.parent / Path(rec).expanduser()).resolve())
    return scenario_from_dict(raw, source=str(p), check_components=check_components)


def schema_markdown() -> str:
    """The schema as Markdown tables (what ``docs/system.md`` shows)."""
    def fmt(v):
        if v is None:
            return "—"
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, list) and v and all(x == v[0] for x in v) and len(v) == 3:
            return _g(v[0])
        if isinstance(v, list):
            return "[" + ", ".join(_g(x) for x in v) + "]" if v else "[]"
        if isinstance(v, dict):
            return "{}"
        return _g(v)

    lines = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for key, spec in TOP.items():
        doc = spec.doc + (f"; at most {_g(spec.max)} ({spec.why})" if spec.max is not None
                          else "")
        lines.append(f"| `{key}` | {fmt(spec.default)} | {spec.unit} | {doc} |")
    out = ["Top level:", "", *lines, ""]
    for table, keys in SCHEMA.items():
        out += [f"`[{table}]`:", "", "| key | default | unit | meaning |", "|---|---|---|---|"]
        for key, spec in keys.items():
            doc = spec.doc + (f" ({', '.join(spec.choices)})" if spec.choices else "")
            if spec.max is not None:
                doc += f"; at most {_g(spec.max)} ({spec.why})"
            out.append(f"| `{key}` | {fmt(spec.default)} | {spec.unit} | {doc} |")
        out.append("")
    return "\n".join(out)


def _g(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


if __name__ == "__main__":  # pragma: no cover
    print(schema_markdown())
