"""Scenario schema: validation messages, shipped scenarios, documented keys."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.system import SCHEMA, builtin_names, builtin_scenario, load_scenario
from cocarry.system.builtin import THESIS_CH6
from cocarry.system.scenario import TOP, scenario_from_dict

REPO = Path(__file__).resolve().parents[2]


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_defaults_fill_every_key():
    sc = scenario_from_dict({})
    for table, keys in SCHEMA.items():
        assert set(sc[table]) == set(keys)
    assert sc.duration == pytest.approx(0.5 + 5.0 + 1.5)   # mjt1: delay + 5 s + settle


@pytest.mark.parametrize("text, words", [
    ('[human]\nmas = 2.0\n', ["unknown key 'mas'", "[human]", "mass"]),
    ('colour = "red"\n', ["unknown key 'colour'"]),
    ('[object]\nmass = -3.0\n', ["object.mass", ">= 0"]),
    ('[human]\nmass = [1.0, -2.0, 1.0]\n', ["human.mass", "> 0"]),
    ('[human]\nstiffness = [1.0, 2.0]\n', ["human.stiffness", "3 numbers"]),
    ('[predictor]\nname = "crystal-ball"\n', ["[predictor]", "crystal-ball"]),
    ('[estimator]\nname = "mind-reader"\n', ["[estimator]", "mind-reader"]),
    ('[trajectory]\npreset = "mjt9"\n', ["trajectory.preset", "mjt9"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\n', ["waypoints and", "times"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\ntimes = [0.0, 1.0, 2.0]\n',
     ["2 points", "3"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\ntimes = [1.0, 0.5]\n',
     ["strictly increasing"]),
    ('[object]\nkind = "sofa"\n', ["object.kind", "sofa"]),
    ('[tank]\nmin = 3.0\nmax = 2.0\n', ["tank", "min < max"]),
    ('[sensor]\nnoise = "yes"\n', ["sensor.noise", "true or false"]),
    ('seed = -1\n', ["seed", "non-negative integer"]),
    ('[[human.changes]]\nstiffness = 10.0\n', ["human.changes[0]", "missing key 't'"]),
    ('[[human.changes]]\nt = 1.0\nstiffnes = 10.0\n', ["unknown key 'stiffnes'"]),
    ('[predictor]\nname = "minjerk"\ngain = 1.5\n', ["predictor.gain", "[0, 1]"]),
    ('[object]\ncompensate_inertia = "predicted"\n', ["compensate_inertia", "needs a predictor"]),
    ('[predictor]\nname = "minjerk"\n[predictor.settings]\nbogus = 1\n', ["[predictor]",
                                                                          "bogus"]),
    ('[limits]\nworkspace_radius = 0.1\nmin_radius = 0.05\n', ["limits.workspace_radius",
                                                                "> 0.15"]),
    ('[limits]\nmax_force = 1e200\n', ["limits.max_force", "<= 1e+06"]),
    ('[limits]\nmax_tcp_speed = 50.0\n', ["limits.max_tcp_speed", "<= 10"]),
])
def test_malformed_scenarios_are_rejected_with_a_clear_message(tmp_path, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(CocarryError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(CocarryError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "[human\nmass = 1\n"))
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "nope.toml")


def test_negative_object_mass_zero_needs_massless():
    with pytest.raises(CocarryError, match="massless"):
        scenario_from_dict({"object": {"kind": "bar", "mass": 0.0}})
    sc = scenario_from_dict({"object": {"kind": "massless", "mass": 0.0}})
    assert sc["object"]["kind"] == "massless"


def test_shipped_scenarios_load_and_thesis_ch6_matches_the_builtin_copy():
    names = builtin_names()
    assert {"thesis-ch6", "push-and-stop"} <= set(names)
    for n in names:
        builtin_scenario(n)
    toml = builtin_scenario("thesis-ch6")
    assert toml.to_dict() == scenario_from_dict(THESIS_CH6).to_dict()
    assert toml["predictor"]["name"].startswith("arx") and toml["predictor"]["horizon"] == 50
    assert toml["estimator"]["name"] == "variable-damping"
    assert toml["trajectory"]["preset"] == "mjt1"


def test_replace_revalidates_and_keeps_the_rest():
    sc = builtin_scenario("thesis-ch6")
    sc2 = sc.replace(predictor={"leak": 0.0})
    assert sc2["predictor"]["leak"] == 0.0 and sc2["predictor"]["name"] == "arx-thesis"
    assert sc2["trajectory"] == sc["trajectory"]
    with pytest.raises(CocarryError, match="human.mass"):
        sc.replace(human={"mass": -1.0})


def test_path_is_centred_on_home():
    sc = scenario_from_dict({"trajectory": {"preset": "mjt1"}})
    start = sc.start_position()
    path = sc.intended_path()
    end = start + path.evaluate(path.times[-1])
    # mjt1 moves +0.5 m in x and +0.15 m in z: centred on home, it ends as far past it
    home = sc["robot"]["home"]
    assert (start[0] + end[0]) / 2 == pytest.approx(home[0])
    assert (start[2] + end[2]) / 2 == pytest.approx(home[2])


def test_every_key_is_documented():
    doc = (REPO / "docs" / "system.md").read_text()
    for key in TOP:
        assert f"`{key}`" in doc, key
    for table, keys in SCHEMA.items():
        assert f"`[{table}]`" in doc, table
        for key in keys:
            assert f"`{key}`" in doc, f"{table}.{key}"


def test_replace_works_for_preset_trajectory_scenarios():
    # regression: replace() used to re-validate the unset waypoints of a preset trajectory
    from cocarry.system import builtin_scenario

    sc = builtin_scenario("thesis-ch6")
    sc2 = sc.replace(object={"compensate": False}, trajectory={"scale": 0.5})
    assert sc2["object"]["compensate"] is False and sc["object"]["compensate"] is True
    assert sc2["trajectory"]["preset"] == "mjt1" and sc2["trajectory"]["scale"] == 0.5


def test_log_layout_is_split_into_controller_and_world_entries():
    from cocarry.system import CONTROLLER_KEYS, LOG_LAYOUT, WORLD_KEYS, CycleRecorder

    assert set(CONTROLLER_KEYS) | set(WORLD_KEYS) == set(LOG_LAYOUT)
    assert not set(CONTROLLER_KEYS) & set(WORLD_KEYS)
    rec = CycleRecorder(4, keys=WORLD_KEYS)
    assert set(rec.rows(2)) == set(WORLD_KEYS) | {"t"}
    assert rec.rows(2)["hand"].shape == (2, 3)
    with pytest.raises(CocarryError, match="nope"):
        CycleRecorder(3, keys=["nope"])


def test_human_inverse_recovers_the_intended_offset():
    # K_h e + D_h de/dt = f: a constant force f at rest means the human intends x + f / K_h
    from cocarry.system.components import make_predictor_or_none

    pred = make_predictor_or_none("human-inverse", 1, 0.002,
                                  {"stiffness": [400.0, 200.0, 100.0], "damping": 40.0})
    x = np.array([0.5, 0.1, 0.3])
    f = np.array([2.0, -1.0, 0.5])
    pred.reset(x)
    for _ in range(2500):       # 5 s = 12 time constants D/K of the softest axis
        out = pred.step(x, f)
    np.testing.assert_allclose(out, x + f / np.array([400.0, 200.0, 100.0]), atol=1e-5)
    # first-order lag: after one time constant D/K (0.1 s on x), 63 % of the offset
    pred.reset(x)
    for _ in range(50):
        out = pred.step(x, f)
    assert (out[0] - x[0]) / (f[0] / 400.0) == pytest.approx(1 - np.exp(-1), abs=0.02)
    with pytest.raises(CocarryError, match="positive"):
        make_predictor_or_none("human-inverse", 1, 0.002, {"stiffness": -1.0})
    with pytest.raises(CocarryError, match="bad settings"):
        make_predictor_or_none("human-inverse", 1, 0.002, {"stifness": 1.0})


def test_minjerk_rates_reports_the_movement_velocity_and_acceleration():
    from cocarry.system.components import make_predictor_or_none

    dt, T = 0.002, 1.0
    pred = make_predictor_or_none("minjerk-rates", 50, dt, {})
    delta = np.array([0.3, -0.1, 0.0])
    t = np.arange(int(1.2 / dt)) * dt
    tau = np.clip(t / T, 0, 1)
    pos = delta * (tau**3 * (10 - 15 * tau + 6 * tau**2))[:, None]
    vel = delta * (30 * tau**2 * (1 - tau) ** 2 / T)[:, None]
    acc = delta * (60 * tau * (1 - tau) * (1 - 2 * tau) / T**2)[:, None]
    pred.reset(pos[0])
    k_mid = int(0.6 / dt)
    for k in range(k_mid + 1):
        pred.step(pos[k], np.zeros(3))
    np.testing.assert_allclose(pred.velocity, vel[k_mid], atol=0.02 * np.abs(vel).max())
    np.testing.assert_allclose(pred.acceleration, acc[k_mid], atol=0.05 * np.abs(acc).max())
    for k in range(k_mid + 1, len(t)):      # the movement is over: no velocity
        pred.step(pos[k], np.zeros(3))
    np.testing.assert_allclose(pred.velocity, 0.0, atol=1e-3)


def test_rates_mode_needs_a_predictor_that_reports_rates():
    from cocarry.system import Pipeline

    sc = builtin_scenario("thesis-ch6").replace(predictor={"use": "rates"})
    with pytest.raises(CocarryError, match="minjerk-rates"):
        Pipeline(sc)


def test_oracle_reports_the_true_intended_velocity():
    from cocarry.system.components import make_predictor_or_none

    sc = builtin_scenario("push-and-stop")
    path, t0 = sc.intended_path(), sc["trajectory"]["start_delay"]
    pred = make_predictor_or_none("oracle", 10, sc.dt, {}, scenario=sc)
    pred.reset()
    x = np.zeros(3)
    k_mid = int(round((t0 + 0.5 * float(path.times[-1])) / sc.dt))
    for _ in range(k_mid + 1):
        out = pred.step(x, np.zeros(3))
    tau = k_mid * sc.dt - t0
    np.testing.assert_allclose(pred.velocity, path.evaluate(np.array([tau]), order=1)[0],
                               atol=1e-12)
    assert np.linalg.norm(pred.velocity) > 0.01
    expected = path.evaluate(np.array([tau + 10 * sc.dt]))[0] - path.evaluate(np.array([tau]))[0]
    np.testing.assert_allclose(out, expected, atol=1e-12)
    with pytest.raises(CocarryError, match="scenario"):
        make_predictor_or_none("oracle", 10, sc.dt, {})


def test_inner_loop_keys_are_validated_and_reach_the_backend():
    from cocarry.robot.sim_backend import DEFAULT_KD, DEFAULT_KP
    from cocarry.system.runner import build_run

    with pytest.raises(CocarryError, match="pd_gain_scale"):
        builtin_scenario("push-and-stop").replace(robot={"pd_gain_scale": -1.0})
    sc = builtin_scenario("push-and-stop").replace(
        robot={"pd_gain_scale": 1.5, "acceleration_feedforward": True})
    _, backend, _, _ = build_run(sc)
    np.testing.assert_allclose(backend.kp, DEFAULT_KP * 2.25)
    np.testing.assert_allclose(backend.kd, DEFAULT_KD * 1.5)
    assert backend.acceleration_feedforward
    assert not build_run(builtin_scenario("push-and-stop"))[1].acceleration_feedforward


def test_docs_list_every_scenario_key_as_the_schema_does():
    """docs/system.md's key tables are schema_markdown()'s output (regenerate them when a key
    changes: ``python -c 'from cocarry.system.scenario import schema_markdown as s;
    print(s())'``)."""
    from pathlib import Path

    from cocarry.system.scenario import schema_markdown

    doc = (Path(__file__).resolve().parents[2] / "docs" / "system.md").read_text()
    assert schema_markdown().strip() in doc
