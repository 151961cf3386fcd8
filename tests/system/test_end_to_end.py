"""End to end: a human pushes the bar and stops; the robot follows and stops too."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.system import METRIC_KEYS, builtin_scenario, run_scenario, write_run
from cocarry.trajectories import read_csv


@pytest.fixture(scope="module")
def push_run():
    return run_scenario(builtin_scenario("push-and-stop"))


def test_robot_follows_a_pushing_human_and_stops_when_they_stop(push_run):
    r = push_run
    m, L, sc = r.metrics, r.log, r.scenario
    for key in METRIC_KEYS:
        assert key in m
        if key != "stable":
            assert np.isfinite(m[key]), key
    assert m["stable"] is True and m["fault"] == ""
    t = L["t"]
    # followed: the TCP moved the human's 0.3 m along x, little elsewhere
    moved = L["tcp"][-1] - L["tcp"][0]
    assert moved[0] == pytest.approx(0.3, abs=0.01)
    assert abs(moved[1]) < 0.01 and abs(moved[2]) < 0.01
    # the human had to push (positive x force while moving), with a sensible magnitude
    moving = (t > 0.5) & (t < 1.5)
    assert np.mean(L["human_force"][moving, 0]) > 1.0
    assert 1.0 < m["peak_interaction_force"] < 25.0
    # the robot measured (compensated) roughly what the human applied
    err = L["force"][moving] - L["human_force"][moving]
    assert np.sqrt(np.mean(err ** 2)) < 1.5
    # stopped: at rest during the last 0.3 s, human force back near zero
    tail = t > t[-1] - 0.3
    speed = np.linalg.norm(np.gradient(L["tcp"], sc.dt, axis=0), axis=1)
    assert np.max(speed[tail]) < 0.01
    assert np.max(np.linalg.norm(L["human_force"][tail], axis=1)) < 1.0
    # bounded: speed limit respected, tracking error of a few centimetres at most
    assert m["max_tcp_speed"] <= sc["limits"]["max_tcp_speed"]
    assert 0.0 < m["rms_tracking_error"] < 0.03
    assert m["min_energy_tank"] > 0
    assert m["realtime_factor"] > 0 and m["control_step_us_p99"] >= m["control_step_us_p50"]


def test_stiffer_admittance_needs_more_force(push_run):
    heavy = run_scenario(push_run.scenario.replace(admittance={"damping": 60.0}))
    assert heavy.metrics["stable"]
    assert heavy.metrics["rms_interaction_force"] > 2 * push_run.metrics["rms_interaction_force"]


def test_run_folder_log_is_readable(push_run, tmp_path):
    from cocarry.system.plots import FIGURES

    out = write_run(push_run, tmp_path / "run", plots=True)
    for name in FIGURES:
        assert (out / name).stat().st_size > 10_000, name
    m = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_KEYS) <= set(m)
    traj = read_csv(out / "signals.csv")
    n = len(push_run.log["t"])
    assert traj.n_samples == n
    assert np.allclose(traj.position, push_run.log["tcp"], atol=1e-6)
    assert np.allclose(traj.extras["fh_x"], push_run.log["human_force"][:, 0], atol=1e-5)
    assert np.allclose(traj.joints, push_run.log["q"], atol=1e-6)
    npz = np.load(out / "signals.npz")
    assert npz["p_c"].shape == (n, 3)


def test_cli_rejects_a_malformed_scenario(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[predictor]\nname = "crystal-ball"\n')
    assert main(["simulate", "--scenario", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "crystal-ball" in err and "error" in err


def test_animation_without_renderer_says_so(push_run, tmp_path, monkeypatch):
    import mujoco

    from cocarry.system.render import render_animation

    def no_gl(*args, **kwargs):
        raise RuntimeError("no OpenGL context")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    msg = render_animation(push_run, tmp_path / "a.gif")
    assert msg.startswith("animation skipped") and "renderer" in msg
    assert not (tmp_path / "a.gif").exists()


def test_the_loop_compiled_from_the_entry_signatures_is_the_one_a_run_uses():
    # prepare() compiles run_cycles for loop_signature() while another process compiles the
    # stages' entries; a run must then find that overload instead of compiling a second one
    from cocarry.core import driver
    from cocarry.system.runner import build_run

    scen = builtin_scenario("push-and-stop")
    _, backend, _, _ = build_run(scen)
    driver.loop_cached(backend.mj)          # compiled or loaded for loop_signature()
    before = set(driver.run_cycles.overloads)
    run_scenario(scen)
    assert driver.loop_signature(backend.mj) in driver.run_cycles.overloads
    assert set(driver.run_cycles.overloads) == before      # the run compiled no other version
