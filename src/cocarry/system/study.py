"""Population studies: one scenario run over many sampled humans, objects and controllers.

A study file (TOML, ``docs/study.md``) names a base scenario and what changes from run to run::

    base = "thesis-ch6"          # a shipped scenario's name or a TOML path (relative to the file)
    n = 200                      # number of samples
    seed = 0
    duration = 10.0              # s, overrides the base scenario's duration
    [set]                        # fixed dotted keys applied to the base
    "limits.max_tcp_speed" = 1.0
    [vary]                       # dotted scenario keys -> distribution
    "human.mass" = { uniform = [0.5, 3.0] }
    "human.stiffness" = { loguniform = [100.0, 2000.0] }
    "human.damping" = { normal = [40.0, 8.0], clip = [5.0, 100.0] }
    "object.mass" = { choice = [1.0, 3.0, 6.0] }
    [random_path]                # random via-point movements (the dataset generator's points)
    waypoints = [2, 4]           # number of via-points (inclusive range)
    length = [0.2, 0.6]          # m, path length
    speed = [0.1, 0.3]           # m/s, mean speed along the path
    axes = [1.0, 1.0, 0.5]       # scale of the generator's coordinates per base axis
    [factors.controller.demo]    # categorical levels, crossed with every sample
    [factors.controller.light]
    "admittance.mass" = 1.0

Each sample ``s`` draws its values from its own stream, ``SeedSequence([seed, s])`` (children:
[vary], [random_path], the run's noise seed), so a sample's values do not depend on the number of
workers, on the order in which runs finish, or on ``n``. With factors, every sample runs once at
every level combination (the same human and sensor noise: paired comparisons); run
``r = s · L + j`` is sample ``s`` at combination ``j``.

Every run goes through :func:`cocarry.system.run_scenario` (the same path as ``cocarry
simulate``). :func:`run_study` runs them on local worker processes (each stays alive: the compiled
code loads once per worker) or as Ray tasks, appends one row per finished run to
``results.csv`` (flushed), resumes an interrupted study, and writes ``summary.json`` and the
figures (:mod:`cocarry.system.study_report`).
"""

from __future__ import annotations

import copy
import csv
import gc
import hashlib
import itertools
import json
import math
import os
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CocarryError
from .overrides import apply_overrides, check_key
from .scenario import Scenario

__all__ = ["DISTRIBUTIONS", "METRIC_COLUMNS", "TIMING_COLUMNS", "Distribution", "Factor",
           "RandomPath", "RunTask", "StudySpec", "load_study", "read_results", "run_study",
           "study_from_dict"]

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice")
"""Distribution names of ``[vary]``."""

METRIC_COLUMNS = (
    "rms_interaction_force", "peak_interaction_force", "rms_tracking_error", "max_tcp_speed",
    "min_energy_tank", "stable", "realtime_factor", "control_step_us_p50", "control_step_us_p99",
    "settled_at_end", "tcp_speed_limit", "tcp_speed_within_limit", "peak_tracking_error",
    "rms_compliant_vs_tcp", "speed_limited_fraction", "simulated_time", "wall_time", "cycles",
    "ik_failures", "torque_saturated_steps",
)
"""The keys of ``metrics.json`` that are numbers or booleans (``min_energy_tank`` is empty
when the tank is off); a test keeps this list equal to a run's metrics."""

TIMING_COLUMNS = ("realtime_factor", "control_step_us_p50", "control_step_us_p99", "wall_time")
"""Metric columns that measure the machine, not the simulation: the only columns that differ
between two runs of the same study."""

TAIL_COLUMNS = ("sample", "seed", "failed", "reason")


# --------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Distribution:
    """One ``[vary]`` entry: ``kind`` in :data:`DISTRIBUTIONS` with its parameters."""

    kind: str
    params: tuple
    clip: tuple[float, float] | None = None

    def sample(self, rng: np.random.Generator):
        """One value (a float, or a ``choice`` option as written)."""
        if self.kind == "uniform":
            return float(rng.uniform(*self.params))
        if self.kind == "loguniform":
            lo, hi = self.params
            return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        if self.kind == "normal":
            x = float(rng.normal(*self.params))
            return float(min(max(x, self.clip[0]), self.clip[1])) if self.clip else x
        if self.kind == "choice":
            return copy.deepcopy(self.params[int(rng.integers(len(self.params)))])
        raise AssertionError(self.kind)  # pragma: no cover

    def extremes(self) -> list:
        """Values that bound the distribution (checked against the scenario at load)."""
        if self.kind in ("uniform", "loguniform"):
            return list(self.params)
        if self.kind == "normal":
            return list(self.clip) if self.clip else [self.params[0]]
        return list(self.params)


def _finite(v, where) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CocarryError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def parse_distribution(value, where: str) -> Distribution:
    """A distribution from its TOML form, e.g. ``{ uniform = [0.5, 3.0] }``."""
    if not isinstance(value, dict):
        raise CocarryError(f"{where}: expected a distribution such as {{ uniform = [lo, hi] }} "
                           f"(one of {', '.join(DISTRIBUTIONS)}), got {value!r}")
    kinds = [k for k in value if k in DISTRIBUTIONS]
    unknown = [k for k in value if k not in DISTRIBUTIONS and k != "clip"]
    if unknown:
        raise CocarryError(f"{where}: unknown distribution {unknown[0]!r} "
                           f"(known: {', '.join(DISTRIBUTIONS)})")
    if len(kinds) != 1:
        raise CocarryError(f"{where}: expected exactly one distribution "
                           f"({', '.join(DISTRIBUTIONS)}), got {sorted(value)}")
    kind = kinds[0]
    p = value[kind]
    if "clip" in value and kind != "normal":
        raise CocarryError(f"{where}: clip only applies to normal")
    if kind == "choice":
        if not isinstance(p, list) or not p:
            raise CocarryError(f"{where}: choice needs a non-empty list of values, got {p!r}")
        for i, x in enumerate(p):
            if isinstance(x, float) and not math.isfinite(x):
                raise CocarryError(f"{where}: choice[{i}] must be finite, got {x!r}")
        return Distribution(kind, tuple(p))
    if not isinstance(p, list) or len(p) != 2:
        raise CocarryError(f"{where}: {kind} needs two numbers, got {p!r}")
    a, b = (_finite(x, f"{where}: {kind}[{i}]") for i, x in enumerate(p))
    if kind == "uniform" and not a < b:
        raise CocarryError(f"{where}: uniform needs low < high, got [{a:g}, {b:g}]")
    if kind == "loguniform" and not 0 < a < b:
        raise CocarryError(f"{where}: loguniform needs 0 < low < high, got [{a:g}, {b:g}]")
    if kind == "normal":
        if not b > 0:
            raise CocarryError(f"{where}: normal needs [mean, std] with std > 0, got {p!r}")
        clip = None
        if "clip" in value:
            c = value["clip"]
            if not isinstance(c, list) or len(c) != 2:
                raise CocarryError(f"{where}: clip needs [low, high], got {c!r}")
            lo, hi = (_finite(x, f"{where}: clip[{i}]") for i, x in enumerate(c))
            if not lo < hi:
                raise CocarryError(f"{where}: clip needs low < high, got {c!r}")
            clip = (lo, hi)
        return Distribution(kind, (a, b), clip)
    return Distribution(kind, (a, b))


# --------------------------------------------------------------------------- random paths
@dataclass(frozen=True)
class RandomPath:
    """``[random_path]``: via-points from :func:`cocarry.trajectories.generate_dataset`
    (coordinates U[-0.5, 0.5] m scaled by ``axes``), rescaled to a path length drawn from
    ``length`` and timed at a mean speed drawn from ``speed`` (each segment's duration is its
    length over that speed, so no segment is faster than the others)."""

    waypoints: tuple[int, int] = (2, 4)
    length: tuple[float, float] = (0.2, 0.6)
    speed: tuple[float, float] = (0.1, 0.3)
    axes: tuple[float, float, float] = (1.0, 1.0, 0.5)

    COLUMNS = ("path.waypoints", "path.length", "path.speed", "path.duration")

    def sample(self, rng: np.random.Generator) -> tuple[dict, dict]:
        """``(overrides, columns)`` of one path."""
        from ..trajectories import generate_dataset

        seed = int(rng.integers(2**63 - 1))
        ds = generate_dataset(1, seed=seed, min_waypoints=self.waypoints[0],
                              max_waypoints=self.waypoints[1], n_dims=3)
        pts = ds.waypoints[0] * np.asarray(self.axes)
        pts = pts - pts[0]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        seg = np.maximum(seg, 1e-6)
        length = float(rng.uniform(*self.length))
        speed = float(rng.uniform(*self.speed))
        pts = pts * (length / float(np.sum(seg)))
        times = np.concatenate([[0.0], np.cumsum(seg * (length / np.sum(seg)) / speed)])
        over = {"trajectory.waypoints": pts.tolist(), "trajectory.times": times.tolist(),
                "trajectory.scale": 1.0}
        cols = {"path.waypoints": len(pts), "path.length": length, "path.speed": speed,
                "path.duration": float(times[-1])}
        return over, cols


def _range(v, where, *, integer=False, positive=True):
    if not isinstance(v, list) or len(v) != 2:
        raise CocarryError(f"{where}: expected [low, high], got {v!r}")
    if integer:
        if any(isinstance(x, bool) or not isinstance(x, int) for x in v):
            raise CocarryError(f"{where}: expected two integers, got {v!r}")
        a, b = v
    else:
        a, b = (_finite(x, f"{where}[{i}]") for i, x in enumerate(v))
    if a > b or (positive and a <= 0):
        raise CocarryError(f"{where}: need {'0 < ' if positive else ''}low <= high, got {v!r}")
    return a, b


def parse_random_path(raw, where: str) -> RandomPath:
    if not isinstance(raw, dict):
        raise CocarryError(f"{where}: [random_path] must be a table")
    allowed = ("waypoints", "length", "speed", "axes")
    for k in raw:
        if k not in allowed:
            raise CocarryError(f"{where}: unknown key {k!r} in [random_path] "
                               f"(allowed: {', '.join(allowed)})")
    d = RandomPath()
    wp = _range(raw["waypoints"], f"{where}: random_path.waypoints", integer=True) \
        if "waypoints" in raw else d.waypoints
    if wp[0] < 2:
        raise CocarryError(f"{where}: random_path.waypoints: need at least 2, got {list(wp)}")
    length = _range(raw["length"], f"{where}: random_path.length") if "length" in raw \
        else d.length
    speed = _range(raw["speed"], f"{where}: random_path.speed") if "speed" in raw else d.speed
    axes = d.axes
    if "axes" in raw:
        a = raw["axes"]
        if not isinstance(a, list) or len(a) != 3:
            raise CocarryError(f"{where}: random_path.axes: expected 3 numbers, got {a!r}")
        axes = tuple(_finite(x, f"{where}: random_path.axes[{i}]") for i, x in enumerate(a))
        if min(axes) < 0 or max(axes) == 0:
            raise CocarryError(f"{where}: random_path.axes: need >= 0 and one > 0, got {a!r}")
    return RandomPath(waypoints=wp, length=length, speed=speed, axes=axes)


# --------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class Factor:
    """A categorical factor: ``levels`` are ``(label, overrides)`` pairs."""

    name: str
    levels: tuple[tuple[str, dict], ...]


@dataclass(frozen=True)
class RunTask:
    """One run of a study: its index, sample, seed, the dotted overrides of the base and the
    table's parameter columns."""

    run: int
    sample: int
    seed: int
    overrides: dict
    columns: dict


SPEC_KEYS = ("base", "n", "seed", "duration", "name", "description", "set", "vary", "factors",
             "random_path", "tune")


@dataclass
class StudySpec:
    """A validated study file (see the module docstring)."""

    base: Scenario
    n: int
    seed: int
    duration: float | None
    name: str
    description: str
    fixed: dict
    vary: dict[str, Distribution]
    factors: tuple[Factor, ...]
    random_path: RandomPath | None
    raw: dict = field(repr=False)
    source: str = "<dict>"
    tune: dict = field(default_factory=dict, repr=False)

    @property
    def levels(self) -> list[tuple[tuple[str, dict], ...]]:
        """Every combination of factor levels (one empty combination without factors)."""
        return list(itertools.product(*(f.levels for f in self.factors)))

    @property
    def n_runs(self) -> int:
        return self.n * len(self.levels)

    def base_scenario(self) -> Scenario:
        """The base with ``duration`` and ``[set]`` applied (what every run starts from)."""
        over = dict(self.fixed)
        if self.duration is not None:
            over["duration"] = self.duration
        return apply_overrides(self.base, over, source=f"{self.source}: base") if over \
            else self.base

    @property
    def columns(self) -> list[str]:
        """The header of ``results.csv``."""
        cols = ["run", *self.vary, *METRIC_COLUMNS, *(f.name for f in self.factors)]
        if self.random_path is not None:
            cols += list(RandomPath.COLUMNS)
        return cols + list(TAIL_COLUMNS)

    def sample(self, s: int) -> tuple[dict, dict, int]:
        """``(overrides, columns, seed)`` of sample ``s`` (see the module docstring)."""
        ss = np.random.SeedSequence([self.seed, s])
        s_vary, s_path, s_seed = ss.spawn(3)
        rng = np.random.default_rng(s_vary)
        over, cols = {}, {}
        for key, dist in self.vary.items():
            v = dist.sample(rng)
            over[key] = v
            cols[key] = v
        if self.random_path is not None:
            o, c = self.random_path.sample(np.random.default_rng(s_path))
            over.update(o)
            cols.update(c)
        seed = int(s_seed.generate_state(1)[0] & 0x7FFFFFFF)
        return over, cols, seed

    def tasks(self) -> list[RunTask]:
        """Every run of the study, in run order."""
        out = []
        combos = self.levels
        for s in range(self.n):
            over, cols, seed = self.sample(s)
            for j, combo in enumerate(combos):
                o, c = {}, dict(cols)
                for f, (label, lv) in zip(self.factors, combo, strict=True):
                    o.update(lv)
                    c[f.name] = label
                o.update(over)
                o["seed"] = seed
                out.append(RunTask(run=s * len(combos) + j, sample=s, seed=seed, overrides=o,
                                   columns=c))
        return out

    def digest(self) -> str:
        """A hash of the study's definition (a resumed study must have the same one)."""
        text = json.dumps({"spec": self.raw, "base": self.base.to_dict()}, sort_keys=True,
                          default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_changes(self, *, n: int | None = None, fixed: dict | None = None) -> StudySpec:
        """A copy with another ``n`` and/or more ``[set]`` keys (what a tuning trial runs)."""
        raw = copy.deepcopy(self.raw)
        if n is not None:
            raw["n"] = n
        if fixed:
            raw["set"] = {**raw.get("set", {}), **fixed}
        return study_from_dict(raw, source=self.source, base=self.base)


def _resolve_base(ref, source: str, here: Path | None) -> Scenario:
    from .cli_support import resolve_scenario

    if not isinstance(ref, str) or not ref:
        raise CocarryError(f"{source}: base: expected a scenario name or TOML path, got {ref!r}")
    p = Path(ref)
    if here is not None and not p.is_absolute() and (here / p).exists():
        p = here / p
    return resolve_scenario(str(p) if p.exists() else ref)


def _overrides_table(raw, where: str) -> dict:
    if not isinstance(raw, dict):
        raise CocarryError(f"{where}: expected a table of dotted scenario keys, got {raw!r}")
    out = {}
    for key, v in raw.items():
        check_key(key, where)
        if key == "seed":
            raise CocarryError(f"{where}: 'seed' is set per run from the study's seed")
        out[key] = v
    return out


def _parse_factors(raw, where: str) -> tuple[Factor, ...]:
    if not isinstance(raw, dict):
        raise CocarryError(f"{where}: [factors] must be a table")
    out = []
    for name, levels in raw.items():
        w = f"{where}: factors.{name}"
        if isinstance(levels, list):            # "estimator.name" = ["constant", "variable-..."]
            check_key(name, w)
            if not levels:
                raise CocarryError(f"{w}: needs at least one level")
            lv = tuple((str(v), {name: v}) for v in levels)
        elif isinstance(levels, dict):          # [factors.NAME.LABEL] tables of dotted keys
            if not levels:
                raise CocarryError(f"{w}: needs at least one level")
            lv = tuple((str(label), _overrides_table(t, f"{w}.{label}"))
                       for label, t in levels.items())
        else:
            raise CocarryError(f"{w}: expected a list of values of the key {name!r} or tables "
                               "of levels [factors.NAME.LEVEL]")
        out.append(Factor(name=name, levels=lv))
    return tuple(out)


def study_from_dict(raw: dict, source: str = "<dict>", here: Path | None = None,
                    base: Scenario | None = None) -> StudySpec:
    """Validate a parsed study file; ``here`` is the folder relative base paths start from."""
    if not isinstance(raw, dict):
        raise CocarryError(f"{source}: a study must be a table")
    for k in raw:
        if k not in SPEC_KEYS:
            raise CocarryError(f"{source}: unknown key {k!r} (allowed: {', '.join(SPEC_KEYS)})")
    if "base" not in raw:
        raise CocarryError(f"{source}: missing key 'base' (a shipped scenario name or a TOML "
                           "path)")
    base = base if base is not None else _resolve_base(raw["base"], source, here)
    n = raw.get("n", 100)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise CocarryError(f"{source}: n: expected a positive integer, got {n!r}")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CocarryError(f"{source}: seed: expected a non-negative integer, got {seed!r}")
    duration = raw.get("duration")
    if duration is not None:
        duration = _finite(duration, f"{source}: duration")
        if duration <= 0:
            raise CocarryError(f"{source}: duration: must be > 0, got {duration!r}")
    for k in ("name", "description"):
        if k in raw and not isinstance(raw[k], str):
            raise CocarryError(f"{source}: {k}: expected a string, got {raw[k]!r}")
    fixed = _overrides_table(raw.get("set", {}), f"{source}: [set]")
    vraw = raw.get("vary", {})
    if not isinstance(vraw, dict):
        raise CocarryError(f"{source}: [vary] must be a table")
    vary = {}
    for key, val in vraw.items():
        check_key(key, f"{source}: [vary]")
        if key == "seed":
            raise CocarryError(f"{source}: [vary]: 'seed' is set per run from the study's seed")
        vary[key] = parse_distribution(val, f"{source}: [vary] {key!r}")
    factors = _parse_factors(raw.get("factors", {}), source)
    rpath = parse_random_path(raw["random_path"], source) if "random_path" in raw else None
    # a key decided in two places is ambiguous
    owners: dict[str, str] = {}
    for f in factors:
        for _, lv in f.levels:
            for k in lv:
                owners.setdefault(k, f"factors.{f.name}")
    for k in vary:
        if k in owners:
            raise CocarryError(f"{source}: {k!r} is both in [vary] and in {owners[k]}")
    if rpath is not None:
        if base["trajectory"].get("recording") is not None:
            raise CocarryError(f"{source}: [random_path] replaces the path, but the base "
                               "follows a recording (trajectory.recording)")
        for k in [*vary, *owners]:
            if k.startswith("trajectory.") and k.split(".")[1] in ("waypoints", "times",
                                                                   "scale", "recording"):
                raise CocarryError(f"{source}: {k!r} conflicts with [random_path]")
    tune = raw.get("tune", {})
    if not isinstance(tune, dict):
        raise CocarryError(f"{source}: [tune] must be a table")
    spec = StudySpec(base=base, n=n, seed=seed, duration=duration,
                     name=raw.get("name", Path(source).stem if source != "<dict>" else "study"),
                     description=raw.get("description", ""), fixed=fixed, vary=vary,
                     factors=factors, random_path=rpath, raw=copy.deepcopy(raw), source=source,
                     tune=tune)
    _check_values(spec)
    return spec


def _check_values(spec: StudySpec) -> None:
    """Every level and every distribution's bounds make a valid scenario (fails at load, naming
    the key, rather than in every run)."""
    base = spec.base_scenario()
    for f in spec.factors:
        for label, lv in f.levels:
            try:
                apply_overrides(base, lv, source=f"{spec.source}: factors.{f.name}.{label}")
            except CocarryError as exc:
                raise CocarryError(str(exc)) from None
    for key, dist in spec.vary.items():
        for v in dist.extremes():
            try:
                apply_overrides(base, {key: v}, check_components=False,
                                source=f"{spec.source}: [vary] {key!r} = {v!r}")
            except CocarryError as exc:
                raise CocarryError(str(exc)) from None


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study TOML file."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such study file: {p}")
    try:
        raw = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CocarryError(f"{p}: not valid TOML ({exc})") from None
    return study_from_dict(raw, source=str(p), here=p.parent)


# --------------------------------------------------------------------------- one run
_WORKER: dict = {}


def _failure_reason(m: dict) -> str:
    if m.get("fault"):
        return str(m["fault"])
    if not m.get("tcp_speed_within_limit", True):
        return "TCP speed above its limit"
    return "non-finite signals"


def run_task(base: dict, task: RunTask) -> dict:
    """Run one task on the base scenario (a plain dict) and return its row. Any exception
    becomes a failed row with its reason; called in worker processes and Ray tasks."""
    from .runner import run_scenario
    from .scenario import scenario_from_dict

    key = json.dumps(base, sort_keys=True, default=str)
    if _WORKER.get("key") != key:
        _WORKER["key"] = key
        _WORKER["base"] = scenario_from_dict(base, source="study base", check_components=False)
    row: dict[str, Any] = {"run": task.run, **task.columns, "sample": task.sample,
                           "seed": task.seed}
    # what exists before the run (the compiled code, its caches, a caller's objects) is out of
    # the cyclic collector's reach during the run: run_scenario's gc.collect() before its loop
    # then walks only this run's objects (70-160 ms per run otherwise)
    gc.freeze()
    try:
        scen = apply_overrides(_WORKER["base"], task.overrides, source=f"run {task.run}")
        m = run_scenario(scen).metrics
        for k in METRIC_COLUMNS:
            row[k] = m.get(k)
        row["failed"] = not bool(m["stable"])
        row["reason"] = "" if m["stable"] else _failure_reason(m)
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, not a crash of the study
        for k in METRIC_COLUMNS:
            row[k] = None
        row["failed"] = True
        msg = str(exc).splitlines()[0] if str(exc) else ""
        row["reason"] = f"{type(exc).__name__}: {msg}"
        if os.environ.get("COCARRY_STUDY_TRACEBACK"):
            traceback.print_exc()
    finally:
        gc.unfreeze()
    return row


def _crashed_row(task: RunTask, exc: BaseException) -> dict:
    row = {"run": task.run, **task.columns, "sample": task.sample, "seed": task.seed,
           **{k: None for k in METRIC_COLUMNS}, "failed": True}
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    row["reason"] = f"worker died: {type(exc).__name__}: {msg}"[:300]
    return row


def _pool_init():
    # worker processes ignore Ctrl-C: the main process stops the study and keeps the table
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------- the table
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "True" if v else "False"
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, list | tuple):
        return json.dumps(v)
    return str(v)


def _parse_cell(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_results(path: str | Path, columns: list[str] | None = None) -> list[dict]:
    """The complete rows of a ``results.csv`` (a line cut by an interruption is dropped), values
    parsed (numbers, booleans, ``None`` for empty cells), in file order."""
    p = Path(path)
    text = p.read_text()
    lines = text.splitlines(keepends=True)
    if not lines:
        return []
    header = next(csv.reader([lines[0]]))
    if columns is not None and header != list(columns):
        raise CocarryError(f"{p}: its columns differ from this study's (another spec?); "
                           "use another --out")
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.endswith("\n"):
            break                       # the last line of an interrupted write
        vals = next(csv.reader([line]))
        if len(vals) != len(header):
            raise CocarryError(f"{p}: line {i} has {len(vals)} cells, expected {len(header)}")
        rows.append({h: _parse_cell(v) for h, v in zip(header, vals, strict=True)})
    return rows


class _Table:
    """``results.csv``, appended one flushed row at a time."""

    def __init__(self, path: Path, columns: list[str], rows: list[dict]):
        self.path, self.columns = path, columns
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:       # rewrite what survived (drops a torn line)
            w = csv.writer(f, lineterminator="\n")
            w.writerow(columns)
            for r in rows:
                w.writerow([_cell(r.get(c)) for c in columns])
        os.replace(tmp, path)
        self.f = open(path, "a", newline="")    # noqa: SIM115 - closed by close()
        self.w = csv.writer(self.f, lineterminator="\n")

    def append(self, row: dict) -> None:
        self.w.writerow([_cell(row.get(c)) for c in self.columns])
        self.f.flush()

    def close(self) -> None:
        self.f.close()


# --------------------------------------------------------------------------- execution
def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _execute_local(base: dict, tasks: list[RunTask], workers: int) -> Iterable[dict]:
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_task(base, t)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # fork: the workers start with what this process has loaded; each stays alive for many runs
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_init)
    try:
        it = iter(tasks)
        pending = set()
        for t in itertools.islice(it, 2 * workers):
            pending.add(ex.submit(run_task, base, t))
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(ex.submit(run_task, base, nxt))
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _execute_ray(base: dict, tasks: list[RunTask], address: str | None,
                 workers: int | None) -> Iterable[dict]:
    try:
        import ray
    except ImportError:
        raise CocarryError("--ray needs Ray: pip install -e '.[cluster]'") from None
    started = False
    if not ray.is_initialized():
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kw["address"] = address
        elif workers:
            kw["num_cpus"] = workers
        # local workers import this copy of cocarry (PYTHONPATH is inherited)
        ray.init(**kw)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
        base_ref = ray.put(base)
        by_ref = {remote.remote(base_ref, t): t for t in tasks}
        pending = list(by_ref)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                try:
                    yield ray.get(r)
                except ray.exceptions.RayError as exc:     # the worker died: a failed row
                    yield _crashed_row(by_ref[r], exc)
    finally:
        if started:
            ray.shutdown()


@dataclass
class StudyResult:
    """What :func:`run_study` did: the output folder, rows (in run order), run counts."""

    out: Path
    rows: list[dict]
    ran: int
    skipped: int
    wall_time: float
    summary: dict | None = None


def run_study(spec: StudySpec, out: str | Path, *, workers: int | None = None,
              ray: bool = False, ray_address: str | None = None, resume: bool = False,
              progress: bool = True, report: bool = True, limit: int | None = None,
              log: Callable[[str], None] | None = None) -> StudyResult:
    """Run a study into ``out`` (``results.csv``, ``study.json``, and with ``report`` the
    ``summary.json`` and figures).

    ``workers`` local processes (default: all cores); ``ray`` runs the runs as Ray tasks on a
    local instance or the cluster at ``ray_address``. ``resume`` continues a study in ``out``
    (same definition), running only the runs not yet in the table. ``limit`` stops after that
    many runs of this call (as an interruption would)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res_path, meta_path = out / "results.csv", out / "study.json"
    columns = spec.columns
    digest = spec.digest()
    rows: list[dict] = []
    if res_path.exists() and not resume:
        raise CocarryError(f"{res_path} exists: pass --resume to continue that study, or "
                           "choose another --out")
    if resume and res_path.exists():
        if meta_path.exists():
            old = json.loads(meta_path.read_text()).get("digest")
            if old != digest:
                raise CocarryError(f"{out}: the study there has another definition "
                                   f"(digest {old} != {digest}); use another --out")
        rows = read_results(res_path, columns)
    base = spec.base_scenario()
    from ..cli._common import write_json

    write_json(meta_path, {"digest": digest, "source": spec.source, "name": spec.name,
                           "n": spec.n, "n_runs": spec.n_runs, "seed": spec.seed,
                           "spec": spec.raw, "base": base.to_dict()})
    done = {r["run"] for r in rows}
    if len(done) != len(rows) or any(not 0 <= r < spec.n_runs for r in done):
        raise CocarryError(f"{res_path}: duplicate or out-of-range run indices")
    tasks = [t for t in spec.tasks() if t.run not in done]
    if limit is not None:
        tasks = tasks[:limit]
    workers = workers or _default_workers()
    if workers < 1:
        raise CocarryError(f"--workers: must be >= 1, got {workers}")
    table = _Table(res_path, columns, rows)
    bar = None
    if progress and tasks:
        from tqdm import tqdm

        bar = tqdm(total=spec.n_runs, initial=len(done), desc=spec.name, unit="run",
                   file=sys.stderr, smoothing=0.05)
    t0 = time.perf_counter()
    ran = failed = 0
    base_dict = base.to_dict()
    try:
        it = (_execute_ray(base_dict, tasks, ray_address, workers if workers else None) if ray
              else _execute_local(base_dict, tasks, workers))
        for row in it:
            table.append(row)
            rows.append(row)
            ran += 1
            failed += bool(row["failed"])
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed, refresh=False)
    finally:
        table.close()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    rows.sort(key=lambda r: r["run"])
    result = StudyResult(out=out, rows=rows, ran=ran, skipped=len(done), wall_time=wall)
    if len(rows) == spec.n_runs:
        _Table(res_path, columns, rows).close()       # the finished table is in run order
        if report:
            from .study_report import write_report

            result.summary = write_report(spec, rows, out, log=log)
    if log:
        rate = ran / wall if wall > 0 else float("inf")
        where = "Ray" if ray else f"{workers} worker{'s' if workers > 1 else ''}"
        log(f"{spec.name}: {ran} runs in {wall:.1f} s ({rate:.2f} runs/s, {where}), "
            f"{len(done)} already done; {len(rows)}/{spec.n_runs} in {res_path}")
    return result
