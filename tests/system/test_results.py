"""Results as tables: RunResult.to_dataframe, load_run, and the data dictionary of every logged
signal (signals.schema.json, docs/api.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.system import builtin_scenario, load_run, run_scenario, write_run
from cocarry.system.runner import LOG_LAYOUT
from cocarry.system.signals import csv_header, signal_schema, signals_markdown

pd = pytest.importorskip("pandas")

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    res = run_scenario(builtin_scenario("push-and-stop").replace(duration=0.6))
    out = write_run(res, tmp_path_factory.mktemp("run") / "push", plots=False)
    return res, out


def test_load_run_round_trips_a_run_folder_as_the_csv_reads(run_dir):
    res, out = run_dir
    back = load_run(out)
    assert back.metrics == json.loads((out / "metrics.json").read_text())
    assert back.scenario.to_dict() == res.scenario.to_dict()
    assert set(back.log) == set(res.log)
    for k in res.log:
        np.testing.assert_array_equal(back.log[k], res.log[k])
    df = back.to_dataframe()
    csv = pd.read_csv(out / "signals.csv")
    assert list(df.columns) == list(csv.columns) == csv_header()
    assert len(df) == len(res.log["t"]) == len(csv)
    # every column is float, the constant ones too (speed_limited, M_x, K_x are constant here)
    assert (csv.dtypes == np.float64).all() and (df.dtypes == np.float64).all()
    assert csv["M_x"].nunique() == 1
    np.testing.assert_allclose(csv.to_numpy(), df.to_numpy(), rtol=1e-8, atol=1e-12)
    # the names are the log's: fh_x is human_force[:, 0], D_y is adm_damping[:, 1]
    np.testing.assert_array_equal(df["fh_x"], res.log["human_force"][:, 0])
    np.testing.assert_array_equal(df["D_y"], res.log["adm_damping"][:, 1])


def test_every_csv_column_has_a_schema_entry_with_unit_and_frame(run_dir):
    _, out = run_dir
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    schema = json.loads((out / "signals.schema.json").read_text())
    assert schema == signal_schema()
    cols = schema["columns"]
    assert list(cols) == header
    for c in header:
        e = cols[c]
        assert e["unit"] and e["frame"] and e["meaning"], c
        assert e["source"] in schema["sources"], c
        assert e["signal"] == "t" or c in LOG_LAYOUT[e["signal"]]
    # what the controller saw vs the ground truth
    assert cols["fx"]["source"] == "controller" and cols["fh_x"]["source"] == "truth"
    assert cols["Kh_z"]["source"] == "truth" and cols["fx_raw"]["source"] == "sensor"


def test_docs_show_the_data_dictionary():
    """docs/api.md's signal table is signals_markdown()'s output (regenerate it with
    ``python -c 'from cocarry.system.signals import signals_markdown as s; print(s())'``)."""
    assert signals_markdown().strip() in (REPO / "docs" / "api.md").read_text()


def test_load_run_names_what_is_missing(tmp_path, run_dir):
    with pytest.raises(CocarryError, match="no run folder"):
        load_run(tmp_path / "nope")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "metrics.json").write_text("{}")
    with pytest.raises(CocarryError, match="signals.npz, scenario.json"):
        load_run(tmp_path / "half")


def test_to_dataframe_without_pandas_says_how_to_install(run_dir, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        run_dir[0].to_dataframe()
