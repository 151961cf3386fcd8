"""Contract of every predictor: shapes, input checks, minjerk, CLI."""

import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.errors import CocarryError
from cocarry.intention import (
    METHODS,
    THESIS_METHODS,
    batch_model,
    make_predictor,
    online_protocol,
    thesis_protocol,
    thesis_tables,
)
from cocarry.intention.minjerk import minjerk_profile
from cocarry.trajectories import MinimumJerkTrajectory, Trajectory, thesis_trajectory


@pytest.mark.parametrize("method", METHODS)
def test_contract_and_input_checks(method):
    p = make_predictor(method, 5)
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
        make_predictor(method, 0)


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
    with pytest.raises(CocarryError, match="unknown predictor"):
        make_predictor("oracle", 5)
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


def test_minjerk_predicts_the_end_of_a_point_to_point_movement():
    traj = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]], [0.0, 1.5])
    motion = traj.sample(500)
    pos = np.vstack([motion.position, np.repeat(motion.position[-1:], 300, axis=0)])
    frc = np.zeros_like(pos)
    H = 100
    mj = online_protocol(make_predictor("minjerk", H), pos, frc)
    cv = online_protocol(make_predictor("cv", H), pos, frc)
    # second half of the movement (deceleration): minjerk knows the motion stops
    sl = slice(400, 750 - H)
    e_mj = np.linalg.norm(mj["error"][sl], axis=1)
    e_cv = np.linalg.norm(cv["error"][sl], axis=1)
    assert np.sqrt(np.mean(e_mj**2)) < 0.15 * np.sqrt(np.mean(e_cv**2))
    np.testing.assert_allclose(minjerk_profile([-1.0, 0.0, 0.5, 1.0, 2.0]),
                               [0.0, 0.0, 0.5, 1.0, 1.0])


def _score_numpy(lag, X, durations, phases):
    """Residual and amplitude of the minimum-jerk fit for every (duration, phase) pair,
    ``(D, P)``, ``(D, P, 3)``: the numpy version of ``minjerk._score_grid``."""
    T = durations[:, None, None]                             # (D, 1, 1)
    tau = phases[None, :, None] - lag[None, None, :] / T     # (D, P, p)
    sc = minjerk_profile(tau)
    sc = sc - sc.mean(axis=2, keepdims=True)
    Xc = X - X.mean(axis=0)
    sxx = np.einsum("dpk,dpk->dp", sc, sc)
    sxy = np.einsum("dpk,kc->dpc", sc, Xc)                   # (D, P, 3)
    ok = sxx > 1e-12
    delta = np.where(ok[..., None], sxy / np.where(ok, sxx, 1.0)[..., None], 0.0)
    explained = np.where(ok, np.einsum("dpc,dpc->dp", sxy, delta), 0.0)
    return np.sum(Xc**2) - explained, delta


def _refit_numpy(pred, X):
    """The minjerk refit as it was written in numpy (the reference of the compiled one)."""
    Ts, taus = pred.durations, pred.phases
    lo_T, hi_T = Ts[0], Ts[-1]
    for _stage in range(6):
        resid, delta = _score_numpy(pred._lag, X, Ts, taus)
        i, j = np.unravel_index(int(np.argmin(resid)), resid.shape)
        best = (delta[i, j], float(Ts[i]), float(taus[j]), float(resid[i, j]))
        dT = (Ts[min(i + 1, len(Ts) - 1)] - Ts[max(i - 1, 0)]) / 2 or Ts[i] * 0.1
        dtau = (taus[min(j + 1, len(taus) - 1)] - taus[max(j - 1, 0)]) / 2 or 0.05
        Ts = np.clip(np.linspace(Ts[i] - dT, Ts[i] + dT, 7), lo_T, hi_T)
        taus = np.clip(np.linspace(taus[j] - dtau, taus[j] + dtau, 7), 0.01, 1.0)
    return best


@pytest.mark.parametrize("window", [1.0, 0.2])
def test_minjerk_compiled_refit_matches_the_numpy_fit(window):
    # windows of noisy minimum-jerk movements at every phase, and at rest: the compiled grid
    # search finds the numpy grid search's cell (T, tau) and amplitude, to rounding
    from cocarry.intention.minjerk import _refit_grid

    pred = make_predictor("minjerk", 50, window=window)
    rng = np.random.default_rng(5)
    p = len(pred._lag)
    n_moving = 0
    for trial in range(60):
        T = rng.uniform(0.5, 4.0)
        tau_now = rng.uniform(0.0, 1.3)
        amp = rng.uniform(-0.4, 0.4, 3) * (trial % 6 != 0)         # every 6th: at rest
        tau = tau_now - pred._lag / T
        X = rng.uniform(-0.5, 0.5, 3) + minjerk_profile(tau)[:, None] * amp
        X = X + rng.normal(0, 2e-4, (p, 3))
        d_ref, T_ref, tau_ref, _ = _refit_numpy(pred, X)
        delta = np.empty(3)
        T_k, tau_k = _refit_grid(np.ascontiguousarray(X), pred._lag, pred.durations,
                                 pred.phases, delta)
        assert T_k == pytest.approx(T_ref, rel=1e-9) and tau_k == pytest.approx(tau_ref,
                                                                               rel=1e-9)
        np.testing.assert_allclose(delta, d_ref, rtol=1e-7, atol=1e-12)
        n_moving += np.linalg.norm(amp) > 0
    assert n_moving >= 40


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
    assert set(data) == {"method", "protocol", "horizon", "n_samples", "axes", "us_per_sample"}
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
