"""Fuzz the input side: the CSV readers, the TOML reader and the scenario schema.

Any input either loads or raises :class:`cocarry.errors.CocarryError` with a message: never
another exception, never a hang (a scenario the schema accepts can be built: finite duration
within the bounds, a finite start pose). ``derandomize=True`` makes the examples the same on
every run (CI is reproducible); the example counts keep the whole file under ~15 s.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cocarry.errors import CocarryError  # noqa: E402
from cocarry.system.scenario import SCHEMA, TOP, load_scenario, scenario_from_dict  # noqa: E402
from cocarry.trajectories import read_csv, read_thesis_recording, read_trajectory  # noqa: E402
from cocarry.trajectories.trajectory import THESIS_COLUMNS  # noqa: E402

# COCARRY_FUZZ_EXAMPLES=5000 python -m pytest tests/test_fuzz_inputs.py: a longer search
FUZZ = settings(max_examples=int(os.environ.get("COCARRY_FUZZ_EXAMPLES", "150")),
                deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])

_DIR = tempfile.TemporaryDirectory(prefix="cocarry-fuzz-")


def _file(data: bytes, suffix: str) -> Path:
    p = Path(_DIR.name) / f"input{suffix}"
    p.write_bytes(data)
    return p


def _loads_or_cocarry_error(fn, *args):
    try:
        fn(*args)
    except CocarryError as exc:
        assert str(exc).strip(), "a CocarryError without a message"


# CSV-ish text: the header names the readers know, numbers, separators, quotes, BOM, NUL
_CSV_WORDS = ["t", "x", "y", "z", "fx", "fy", "fz", "vx", "vy", "vz", "qw", "qx", "qy", "qz",
              *THESIS_COLUMNS, "0", "1", "-2.5", "1e300", "-1e308", "nan", "inf", "0.002",
              "0.004", "", " ", ",", ", ", "\n", "\r\n", '"', "\ufeff", "\x00", "1e-320", "x,y"]
csv_text = st.lists(st.sampled_from(_CSV_WORDS), max_size=60).map("".join)
csv_like = st.one_of(
    csv_text.map(lambda s: s.encode("utf-8")),
    st.binary(max_size=200),
    st.builds(lambda h, rows: (h + "\n" + rows).encode("utf-8"),
              st.sampled_from(["t,x,y,z", "t,x,y,z,fx,fy,fz", ", ".join(THESIS_COLUMNS),
                               "\ufefft,x,y,z"]), csv_text),
)


@FUZZ
@given(csv_like)
def test_csv_readers_load_or_raise_cocarry_error(data):
    p = _file(data, ".csv")
    _loads_or_cocarry_error(read_csv, p)
    _loads_or_cocarry_error(read_trajectory, p, "auto", 50.0)
    _loads_or_cocarry_error(read_thesis_recording, p, 50.0)


_TOML_WORDS = ["name", "duration", "dt", "seed", "[trajectory]", "[robot]", "[predictor]",
               "[[human.changes]]", "[sensor]", "preset", "waypoints", "times", "substeps",
               "horizon", "scale", "=", " = ", "\n", '"mjt1"', '"x"', "0", "1", "0.2", "-1",
               "1e300", "nan", "inf", "true", "[", "]", "[[0,0,0],[0.1,0,0]]", "[0, 1]", "{",
               "}", ",", "#", "\ufeff", "\x00", "'''", '"""', "[" * 50]
toml_text = st.lists(st.sampled_from(_TOML_WORDS), max_size=40).map("".join)


@FUZZ
@given(st.one_of(toml_text.map(lambda s: s.encode("utf-8")), st.binary(max_size=200)))
def test_toml_reader_loads_or_raises_cocarry_error(data):
    _loads_or_cocarry_error(load_scenario, _file(data, ".toml"), False)


# random scenario tables: the schema's own keys (and some unknown ones), mostly with a value of
# the key's kind (so that the checks behind the type checks are reached) drawn with extremes
_num = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
                 st.sampled_from([0, 0.0, 1e-9, 0.002, 0.2, 1.0, 5.0, 600.0, 601.0, 1e300]))
_pos = st.floats(1e-6, 1e3)
_any = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
                 st.booleans(), st.text(max_size=5), st.none(), st.lists(st.integers(), max_size=3))
_vec3 = st.one_of(_num, st.lists(_num, min_size=3, max_size=3), st.lists(_pos, min_size=3,
                                                                         max_size=3))
_NAMES = ["mjt1", "mjt3", "MJT2", "bar", "box", "massless", "none", "cv", "hold", "arx",
          "constant", "velocity", "position", "rates", "predicted", "commanded", ""]
_KIND = {
    "number": _num, "number+": st.one_of(_num, _pos), "number0+": st.one_of(_num, _pos),
    "int0+": st.integers(-3, 2**64), "int+": st.integers(-3, 2**64), "bool": st.booleans(),
    "str": st.sampled_from(_NAMES), "choice": st.sampled_from(_NAMES),
    "vec3": _vec3, "vec3+": _vec3, "vec3_0+": _vec3,
    "quat": st.lists(_num, min_size=4, max_size=4), "table": st.just({}),
    "points": st.lists(st.lists(st.one_of(st.floats(-2, 2), _num), min_size=3, max_size=3),
                       min_size=2, max_size=4),
    "times": st.lists(st.one_of(st.floats(0, 20), _num), min_size=2, max_size=4)
    .map(sorted),
    "bias": st.lists(st.fixed_dictionaries({"t": _num, "force": _vec3}), max_size=2),
    "interval": st.one_of(st.lists(_num, min_size=2, max_size=2), st.lists(_num, max_size=3)),
    "changes": st.lists(st.fixed_dictionaries({"t": _num}, optional={"mass": _vec3,
                                                                    "stiffness": _vec3}),
                        max_size=2),
}


def _value(key):
    return st.one_of(_KIND[key.kind], _KIND[key.kind], _KIND[key.kind], _any)


def _table(name):
    return st.fixed_dictionaries({}, optional={**{k: _value(v) for k, v in SCHEMA[name].items()},
                                               "unknown": _any})


scenario_dict = st.fixed_dictionaries(
    {}, optional={**{k: _value(v) for k, v in TOP.items()},
                  **{t: _table(t) for t in SCHEMA}, "bogus": _any})


@FUZZ
@given(scenario_dict)
def test_scenario_schema_accepts_or_raises_cocarry_error(raw):
    try:
        scen = scenario_from_dict(raw, check_components=False)
    except CocarryError as exc:
        assert str(exc).strip()
        hypothesis.event("refused")
        return
    hypothesis.event("accepted")
    # what the schema accepts is a scenario a run can be built from
    d = scen.duration
    assert math.isfinite(d) and 0 < d <= 600
    assert 10 <= d / scen.dt <= 300_000
    assert all(math.isfinite(v) for v in scen.start_position())
