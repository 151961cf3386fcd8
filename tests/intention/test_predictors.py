"""Contract of every predictor: shapes, input checks, baselines, CLI."""

import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.errors import CocarryError
from cocarry.intention import (
    METHODS,
    NAMES,
    THESIS_METHODS,
    batch_model,
    make_predictor,
    online_protocol,
    thesis_protocol,
    thesis_tables,
)
from cocarry.trajectories import Trajectory, thesis_trajectory

_MOTION = {"position": np.zeros((30, 3)), "velocity": np.zeros((30, 3)),
           "acceleration": np.zeros((30, 3))}
_SETTINGS = {"oracle": _MOTION,
             "oracle-freehand": {"position": _MOTION["position"], "velocity": _MOTION["velocity"],
                                 "mass": 2.0, "damping": 40.0, "stiffness": 400.0}}


@pytest.mark.parametrize("method", NAMES)
def test_contract_and_input_checks(method):
    p = make_predictor(method, 5, **_SETTINGS.get(method, {}))
    p.reset(np.zeros(3))
    out = p.step(np.zeros(3), np.zeros(3))
    assert out.shape == (3,) and np.isfinite(out).all()
    for bad in ([np.nan, 0, 0], [0, np.inf, 0]):
        with pytest.raises(CocarryError, match="non-finite"):
            p.step(bad, np.zeros(3))
        with pytest.raises(CocarryError, match="non-finite"):
            p.step(np.zeros(3), bad)
    with pytest.raises(CocarryError, match="shape"):
        p.step(np.zeros(2), np.zeros(3))
    with pytest.raises(CocarryError, match="x0"):
        p.reset([0, 0, np.nan])
    with pytest.raises(CocarryError, match="mismatched lengths"):
        online_protocol(p, np.zeros((20, 3)), np.zeros((19, 3)))
    pos = np.zeros((20, 3))
    pos[3, 1] = np.nan
    with pytest.raises(CocarryError, match="position"):
        online_protocol(p, pos, np.zeros((20, 3)))
    with pytest.raises(CocarryError, match="horizon"):
        make_predictor(method, -1 if method == "human-inverse" else 0,
                       **_SETTINGS.get(method, {}))
    # the compiled cycle steps the same two arrays: the entries on core_arrays give step()
    from cocarry.core.entry import call_pred_reset, call_pred_step
    from cocarry.core.pred_common import OUT

    rng = np.random.default_rng(1)
    X, F = np.cumsum(rng.normal(0, 1e-3, (60, 3)), axis=0), rng.normal(0, 3, (60, 3))
    p.reset(X[0])
    ref = np.array([p.step(X[k], F[k]) for k in range(60)])
    P, S = p.core_arrays
    step, reset = p.core_entries
    call_pred_reset(reset, P, S, X[0].copy())
    o = np.zeros(OUT.size)
    for k in range(60):
        o[:] = 0.0
        call_pred_step(step, P, S, X[k].copy(), F[k].copy(), o)
        np.testing.assert_array_equal(o[OUT.ix.x_hat], ref[k])
    assert (o[OUT.ix.rates] == 1.0) == p.reports_rates


@pytest.mark.parametrize("method", THESIS_METHODS)
def test_thesis_protocol_input_checks(method):
    m = batch_model(method)
    with pytest.raises(CocarryError, match="mismatched lengths"):
        thesis_protocol(m, np.zeros((100, 3)), np.zeros((99, 3)), 20)
    frc = np.zeros((100, 3))
    frc[50, 2] = np.inf
    with pytest.raises(CocarryError, match="force"):
        thesis_protocol(m, np.zeros((100, 3)), frc, 20)
    with pytest.raises(CocarryError, match="min_p"):
        thesis_protocol(m, np.zeros((100, 3)), np.zeros((100, 3)), 20, min_p=100)


def test_unknown_method_and_settings():
    with pytest.raises(CocarryError, match="unknown predictor") as err:
        make_predictor("crystal-ball", 5)
    assert all(name in str(err.value) for name in NAMES)
    assert set(METHODS) < set(NAMES)
    with pytest.raises(CocarryError, match="intended motion"):
        make_predictor("oracle", 5)
    with pytest.raises(CocarryError, match="mass, damping and stiffness"):
        make_predictor("oracle-freehand", 5, position=np.zeros((3, 3)),
                       velocity=np.zeros((3, 3)))
    with pytest.raises(CocarryError, match="bad settings"):
        make_predictor("cv", 5, colour="red")
    with pytest.raises(CocarryError, match="window"):
        make_predictor("cv", 5, window=0)
    with pytest.raises(CocarryError, match="no thesis-protocol"):
        batch_model("hold")


def test_baselines_closed_form():
    t = np.arange(100) * 0.002
    pos = np.column_stack([t * 0.3, -t * 0.1, np.full_like(t, 0.5)])
    frc = np.zeros_like(pos)
    cv = online_protocol(make_predictor("cv", 10), pos, frc)
    np.testing.assert_allclose(cv["error"][1:], 0.0, atol=1e-14)   # exact on a ramp
    hold = online_protocol(make_predictor("hold", 10), pos, frc)
    np.testing.assert_allclose(hold["error"], pos[10:] - pos[:-10], atol=0)


def test_thesis_tables_are_shipped_data():
    tab = thesis_tables()
    assert tab["max_error"]["mjt3"]["x"]["150"] == -0.4236
    assert tab["end_error"]["mjt1"]["x"]["20"] == 0.0236
    assert set(tab["mean_error"]) == {"mjt1", "mjt2", "mjt3", "mjt4"}


def test_predict_cli_json_keys(tmp_path):
    tr = thesis_trajectory("mjt2", mass=5.0)
    csv = Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(tmp_path / "m.csv")
    out = tmp_path / "r.json"
    png = tmp_path / "r.png"
    assert main(["predict", "--input", str(csv), "--method", "arx-online", "--horizon", "10",
                 "--json", str(out), "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"method", "protocol", "horizon", "n_samples", "axes", "us_per_sample",
                         "diverged", "diverged_axes"}
    assert data["diverged"] is False and data["diverged_axes"] == []
    assert data["n_samples"] == tr.n_samples and data["protocol"] == "online"
    for ax in "xyz":
        assert set(data["axes"][ax]) == {"max_abs_error", "end_error", "mean_error", "rmse"}
    assert data["axes"]["x"]["rmse"] < 1e-3
    assert png.stat().st_size > 10000
    out2 = tmp_path / "t.json"
    assert main(["predict", "--input", str(csv), "--method", "arx", "--horizon", "50",
                 "--protocol", "thesis", "--json", str(out2)]) == 0
    d2 = json.loads(out2.read_text())
    assert d2["protocol"] == "thesis" and abs(d2["axes"]["x"]["max_abs_error"]) < 1e-5
    assert main(["predict", "--input", str(csv), "--method", "hold", "--horizon", "10",
                 "--protocol", "thesis"]) == 2
    assert main(["predict", "--input", str(tmp_path / "missing.csv"), "--method", "hold",
                 "--horizon", "10"]) != 0


def test_predict_cli_on_a_thesis_recording(physical_recordings, tmp_path):
    out = tmp_path / "rec.json"
    assert main(["predict", "--input", str(physical_recordings[0]), "--format", "thesis",
                 "--rate", "50", "--method", "cv", "--horizon", "10", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["n_samples"] == 455 and data["method"] == "cv"
    # base-frame force is used: arx-online runs and stays within a few cm at H = 10
    assert main(["predict", "--input", str(physical_recordings[0]), "--format", "thesis",
                 "--rate", "50", "--method", "arx-online", "--horizon", "10", "--json",
                 str(out)]) == 0
    assert max(json.loads(out.read_text())["axes"][a]["rmse"] for a in "xyz") < 0.02
    # the sample rate is required for thesis recordings
    assert main(["predict", "--input", str(physical_recordings[0]), "--format", "thesis",
                 "--method", "cv", "--horizon", "10"]) == 2


@pytest.fixture(scope="module")
def _mjt2_csv(tmp_path_factory):
    tr = thesis_trajectory("mjt2", mass=5.0)
    return str(Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(
        tmp_path_factory.mktemp("cli") / "m.csv"))


@pytest.mark.parametrize("extra, message", [
    (["--set", "coupled=maybe"], "--set coupled: expected true or false, got 'maybe'"),
    (["--set", "lam=abc"], "--set lam: expected a number, got 'abc'"),
    (["--set", "nb=2.5"], "--set nb: expected an integer, got '2.5'"),
    (["--set", "d_scale=fast"], "--set d_scale: expected a number or none, got 'fast'"),
    (["--set", "colour=red"], "--set colour: unknown setting for arx-online"),
    (["--set", "lam"], "--set: expected KEY=VALUE"),
])
def test_predict_cli_set_values_are_parsed_by_type(_mjt2_csv, capsys, extra, message):
    args = ["predict", "--input", _mjt2_csv, "--method", "arx-online", "--horizon", "10"]
    assert main(args + extra) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_predict_cli_set_values_reach_the_predictor(_mjt2_csv, tmp_path):
    from cocarry.cli.commands.predict import _settings

    got = _settings(["coupled=true", "nb=3", "lam=0.99", "d_scale=none", "bias=off"],
                    "arx-online")
    assert got == {"coupled": True, "nb": 3, "lam": 0.99, "d_scale": None, "bias": False}
    assert type(got["nb"]) is int and type(got["lam"]) is float
    assert _settings(["force_gain=5"], "narx", "thesis") == {"force_gain": 5.0}
    # a valid setting changes the result (coupled RLS differs from the per-axis one)
    base = ["predict", "--input", _mjt2_csv, "--method", "arx-online", "--horizon", "10"]
    outs = []
    for flag in ("false", "true"):
        out = tmp_path / f"{flag}.json"
        assert main(base + ["--set", f"coupled={flag}", "--json", str(out)]) == 0
        outs.append(json.loads(out.read_text())["axes"]["x"]["rmse"])
    assert outs[0] != outs[1]


def test_predict_cli_min_p_is_validated_under_its_own_name(_mjt2_csv, capsys):
    args = ["predict", "--input", _mjt2_csv, "--method", "arx", "--horizon", "50",
            "--protocol", "thesis"]
    for bad in ("-4", "0"):
        assert main(args + ["--min-p", bad]) == 2
        err = capsys.readouterr().err
        assert "min_p" in err and "horizon" not in err
    assert main(args + ["--min-p", "60"]) == 0


def test_step_rejects_cancelling_infinities_with_a_clear_error():
    from cocarry.errors import CocarryError
    from cocarry.intention import make_predictor

    p = make_predictor("cv", 10)
    p.reset(np.zeros(3))
    with pytest.raises(CocarryError, match="non-finite"):
        p.step(np.array([np.inf, -np.inf, 0.0]), np.zeros(3))
    with pytest.raises(CocarryError, match="non-finite"):
        p.step(np.zeros(3), np.array([1e308, 1e308, 0.0]))
