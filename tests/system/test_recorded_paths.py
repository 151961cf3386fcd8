"""A recorded path as the simulated human's intention: the scenario keys, the closed loop, the
``cocarry simulate --recording`` flags, the real-paths experiment's pieces and (when
``../shared`` is present) the thesis recordings."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.system import builtin_scenario, load_scenario, run_scenario, scenario_from_dict

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "trajectories"))
from test_recorded import jittered_samples, write_recording  # noqa: E402


def _short_recording(path, seconds=2.0, fmt="thesis"):
    """The first reach of the known path, cut after ``seconds`` of motion and held."""
    _, x = jittered_samples(0)
    n = int(seconds * 50)
    x = np.vstack([x[:n], np.repeat(x[n - 1:n], 10, axis=0)])
    return write_recording(path, x, fmt=fmt)


def _one_line(fn, *words):
    with pytest.raises(CocarryError) as ei:
        fn()
    msg = str(ei.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_relative_recording_resolves_from_the_toml_folder(tmp_path, monkeypatch):
    sub = tmp_path / "scen"
    (sub / "data").mkdir(parents=True)
    _short_recording(sub / "data" / "rec.csv")
    toml = sub / "r.toml"
    toml.write_text('[trajectory]\nrecording = "data/rec.csv"\nformat = "thesis"\nrate = 50\n'
                    'start_delay = 0.2\nsettle = 0.3\n')
    monkeypatch.chdir(tmp_path)                     # not the TOML's folder
    sc = load_scenario(toml)
    assert Path(sc["trajectory"]["recording"]) == (sub / "data" / "rec.csv").resolve()
    p = sc.intended_path()
    assert sc.duration == pytest.approx(0.2 + p.duration + 0.3)
    assert p.duration == pytest.approx((110 - 1) / 50 + 2 * p.pad)
    # the scenario's dict (scenario.json) reloads to the same path
    again = scenario_from_dict(sc.to_dict())
    np.testing.assert_array_equal(again.intended_path().samples, p.samples)


def test_recording_key_errors(tmp_path):
    rec = _short_recording(tmp_path / "rec.csv")
    base = {"trajectory": {"recording": str(rec), "format": "thesis", "rate": 50}}
    _one_line(lambda: scenario_from_dict({"trajectory": {"recording": str(rec)}}),
              "trajectory.recording", "no timestamps", "rate")
    _one_line(lambda: scenario_from_dict({"trajectory": {**base["trajectory"],
                                                         "waypoints": [[0, 0, 0], [0.1, 0, 0]],
                                                         "times": [0, 1]}}),
              "exclude each other")
    _one_line(lambda: scenario_from_dict({"trajectory": {"rate": 50}}),
              "trajectory.rate", "recording is not set")
    _one_line(lambda: scenario_from_dict({"trajectory": {**base["trajectory"],
                                                         "trim": [1.0, 0.5]}}),
              "trajectory.trim", "t0 < t1")
    _one_line(lambda: scenario_from_dict({"trajectory": {**base["trajectory"],
                                                         "trim": [0.5, 30.0]}}),
              "trajectory.recording", "outside the recording")
    _one_line(lambda: scenario_from_dict({"trajectory": {**base["trajectory"],
                                                         "recording": str(tmp_path / "x.csv")}}),
              "trajectory.recording", "no such file")
    # a path that leaves the UR10e's reach (its 0.3 m reach x 8, centred on robot.home)
    _one_line(lambda: scenario_from_dict({"trajectory": {**base["trajectory"], "scale": 8.0}}),
              "leaves the UR10e's reach", "workspace_radius", "trajectory.scale")
    _one_line(lambda: scenario_from_dict({"trajectory": {"preset": "mjt3"}}),
              "intended path leaves the UR10e's reach")


def test_a_recorded_path_drives_the_simulated_human(tmp_path):
    """Closed loop (the demo's controller, compiled) on a short synthetic recording: stable,
    and the human's intended hand position in the log is the hand's start plus the path's
    offsets at ``t − start_delay``."""
    rec = _short_recording(tmp_path / "rec.csv")
    sc = builtin_scenario("thesis-ch6").replace(trajectory={
        "recording": str(rec), "format": "thesis", "rate": 50, "start_delay": 0.2,
        "settle": 0.5})
    r = run_scenario(sc)
    assert r.metrics["stable"], r.metrics["fault"]
    assert r.metrics["max_tcp_speed"] <= sc["limits"]["max_tcp_speed"]
    path = sc.intended_path()
    t = np.arange(len(r.log["t"])) * sc.dt
    tau = np.clip(t - 0.2, 0.0, path.duration)
    hint = r.log["hand_intended"]
    np.testing.assert_allclose(hint - hint[0], path.evaluate(tau), atol=1e-12)
    assert np.linalg.norm(hint[-1] - hint[0]) > 0.2          # the hand did move ~0.3 m
    assert r.metrics["rms_tracking_error"] < 0.01


def test_simulate_recording_flags(tmp_path, capsys):
    from cocarry.cli import main

    rec = _short_recording(tmp_path / "rec.csv")
    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "push-and-stop", "--recording", str(rec),
               "--format", "thesis", "--rate", "50", "--trim", "0", "1.5", "--no-plots",
               "--no-csv", "--quiet", "--out", str(out)])
    assert rc == 0
    sc = json.loads((out / "scenario.json").read_text())
    assert sc["trajectory"]["recording"] == str(rec.resolve())
    assert sc["trajectory"]["trim"] == [0.0, 1.5] and sc["trajectory"]["rate"] == 50.0
    m = json.loads((out / "metrics.json").read_text())
    assert m["stable"]
    # the run lasts the trimmed recording (1.5 s + the padding) + the scenario's delay/settle
    again = scenario_from_dict(sc)
    assert again.intended_path().meta["samples"] == 76
    assert m["simulated_time"] == pytest.approx(again.duration, abs=0.004)
    rc = main(["simulate", "--scenario", "push-and-stop", "--rate", "50", "--quiet",
               "--out", str(out)])
    assert rc == 2
    assert "--rate need --recording" in capsys.readouterr().err
    rc = main(["simulate", "--scenario", "push-and-stop", "--recording", str(rec), "--rate", "50",
               "--scale", "8", "--quiet", "--out", str(out)])
    assert rc == 2
    assert "leaves the UR10e's reach" in capsys.readouterr().err


def test_predictor_error_against_closed_forms():
    from cocarry.experiments.real_paths import predictor_error

    t = np.arange(300) * 0.002
    tcp = np.column_stack([0.1 * t, np.zeros_like(t), np.zeros_like(t)])   # 0.1 m/s along x
    H = 50
    xh = np.full_like(tcp, np.nan)
    xh[:-H] = tcp[H:]                               # a perfect prediction ...
    xh[:-H][::7] += [0.0, 0.003, 0.004]             # ... 5 mm off on every 7th cycle
    e = predictor_error({"x_hat": xh, "tcp": tcp}, H)
    k = np.arange(300 - H)
    assert e["samples"] == 250
    assert e["max"] == pytest.approx(0.005)
    assert e["rms"] == pytest.approx(0.005 * np.sqrt(np.mean(k % 7 == 0)))
    assert e["rms_hold"] == pytest.approx(0.1 * H * 0.002)       # no motion: v H dt


def test_assistance_conditions_share_the_rotation_of_d():
    from cocarry.experiments import assistance as A
    from cocarry.experiments.real_paths import assistance_conditions

    conds = assistance_conditions()
    d = A.BEST_CANDIDATES[A.BEST_LABEL]["admittance"]
    same = [v for k, v in conds.items() if k.endswith("(d)'s rotation")]
    assert len(same) == 5
    for v in same:
        for key in ("rot_mass", "rot_stiffness", "rot_damping"):
            assert v["admittance"][key] == d[key]


def test_the_thesis_recordings_run_stable(physical_recordings):
    """Done means: both recordings (50 Hz) run stable with the demo and the best assistance
    configuration, with the measured TCP speed within its limit."""
    from cocarry.experiments.real_paths import configurations, trajectory_table

    for path in physical_recordings:
        for label, sc in configurations(trajectory_table(path, "thesis", 50.0)).items():
            m = run_scenario(sc).metrics
            assert m["stable"], (path.name, label, m["fault"])
            assert m["max_tcp_speed"] <= sc["limits"]["max_tcp_speed"], (path.name, label)


def test_speed_after_stop_against_a_constructed_log():
    from cocarry.experiments.real_paths import speed_after_stop

    dt = 0.002
    t = np.arange(2000) * dt                                   # 4 s
    hand = np.zeros((2000, 3))
    hand[:, 0] = np.minimum(t, 1.0) * 0.2                      # the hand stops at 1 s
    tcp = np.zeros((2000, 3))
    tcp[:, 1] = np.where(t < 2.5, 0.0, (t - 2.5) * 0.05)        # creeps at 5 cm/s from 2.5 s
    a = speed_after_stop({"t": t, "hand_intended": hand, "tcp": tcp}, dt)
    assert a["t_stop"] == pytest.approx(1.0, abs=dt)
    assert a["window"] == pytest.approx(4.0 - dt - 2.0, abs=2 * dt)
    assert a["max_speed"] == pytest.approx(0.05, rel=1e-9)
    tcp[:, 1] = np.where(t < 1.5, t * 0.05, 0.075)              # stops before t_stop + 1 s
    assert speed_after_stop({"t": t, "hand_intended": hand, "tcp": tcp}, dt)["max_speed"] == 0.0
