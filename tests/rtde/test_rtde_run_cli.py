"""``cocarry run`` on the fake robot and ``--dry-run`` on the simulation."""

from __future__ import annotations

import json
import time

import pytest

from cocarry.cli import main
from cocarry.trajectories import read_csv

SCEN = "push-and-stop"  # shipped scenario: no predictor, constant admittance


def test_run_on_fake_robot_writes_log(fake_robot, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", SCEN, "--duration", "0.2", "--yes",
               "--out", str(out), "--quiet"])
    assert rc == 0
    assert "payload compensation off" in capsys.readouterr().out
    assert len(fake_robot.calls_named("servoL")) == 100
    names = [c[1] for c in fake_robot.calls]
    assert names.index("zeroFtSensor") < names.index("servoL")
    assert names[-4:-2] == ["servoStop", "stopScript"]
    traj = read_csv(out / "signals.csv")
    assert traj.n_samples == 100 and "cmd_x" in traj.extras
    m = json.loads((out / "metrics.json").read_text())
    assert m["mode"] == "robot" and m["stop_reason"] == "" and m["timing"]["n_cycles"] == 100


def test_run_thesis_ch6_on_fake_robot(fake_robot, capsys):
    # a preset-trajectory scenario with payload compensation (switched off for the real robot)
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", "thesis-ch6", "--duration", "0.1",
               "--yes", "--quiet"])
    out = capsys.readouterr()
    assert rc == 0 and "payload compensation off" in out.out
    assert len(fake_robot.calls_named("servoL")) == 50
    # its 3 kg, 1 m bar: 3 * 9.81 * 0.5 = 14.7 N·m on the wrist, beyond the sensor's 10 N·m
    assert "about 14.7 N·m at rest" in out.err and "beyond the sensor's ±10 N·m" in out.err


def test_run_warns_only_about_heavy_objects(fake_robot, capsys):
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", "massless-object", "--duration",
               "0.02", "--yes", "--quiet"])
    assert rc == 0 and "N·m at rest" not in capsys.readouterr().err


def test_run_fault_exits_3_with_reason(fake_robot, tmp_path, capsys):
    fake_robot.inject("emergency_stop", at_cycle=30)
    out = tmp_path / "run"
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", SCEN, "--duration", "1", "--yes",
               "--out", str(out), "--quiet"])
    assert rc == 3
    assert "emergency stop" in capsys.readouterr().err
    assert fake_robot.calls_named("servoStop")[0][0] == 30
    m = json.loads((out / "metrics.json").read_text())
    assert m["stopped_by_safety"] and "emergency" in m["stop_reason"]


def test_run_needs_confirmation_without_terminal(fake_robot, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin.isatty", lambda: False, raising=False)
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", SCEN, "--duration", "0.1"])
    assert rc == 2 and "--yes" in capsys.readouterr().err
    assert fake_robot.calls == []


@pytest.mark.parametrize("argv, message", [
    (["--robot", "192.0.2.1", "--dry-run", "--scenario", SCEN], "not allowed with"),
    (["--scenario", SCEN], "one of the arguments"),
    (["--robot", "192.0.2.1", "--scenario", SCEN, "--no-realtime", "--yes"], "--no-realtime"),
    (["--dry-run", "--scenario", SCEN, "--yes"], "only with --robot"),
    (["--robot", "192.0.2.1", "--scenario", SCEN, "--duration", "-1", "--yes"], "--duration"),
    (["--robot", "192.0.2.1", "--scenario", "no_such.toml", "--yes"], "no_such"),
    (["--robot", "192.0.2.1", "--scenario", SCEN, "--lookahead", "0.01", "--yes"],
     "lookahead_time"),
    (["--robot", "192.0.2.1", "--scenario", SCEN, "--max-step", "0", "--yes"], "--max-step"),
    (["--robot", "not an ip", "--scenario", SCEN, "--yes"], "not a valid IP"),
])
def test_run_bad_arguments(fake_robot, capsys, argv, message):
    try:
        rc = main(["run", *argv])
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    assert rc == 2
    assert message in capsys.readouterr().err
    assert fake_robot.calls == []  # refused before connecting


def test_unreachable_robot_fails_within_seconds(capsys):
    # the real backend factory (no fake): nothing listens on 127.0.0.1:30004 (loopback only)
    t0 = time.perf_counter()
    rc = main(["run", "--robot", "127.0.0.1", "--scenario", SCEN, "--duration", "0.1", "--yes",
               "--connect-timeout", "1", "--quiet"])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert rc == 2 and elapsed < 5.0
    try:
        import rtde_control  # noqa: F401
    except ImportError:
        assert "ur-rtde" in err
    else:
        assert "could not reach the robot at 127.0.0.1" in err


# not compared: timings, and which simulation loop ran (simulate takes the compiled one when
# the scenario is covered; its log is bit-identical to the Python loop's)
TIMING_METRICS = {"wall_time", "realtime_factor", "control_step_us_p50", "control_step_us_p99",
                  "dry_run", "engine", "engine_reason"}


def _compare_dry_run_with_simulate(tmp_path, scenario_file: str, duration: float | None):
    """Same scenario, same seed: the safety-wrapped real-robot loop on the simulation backend
    must reproduce `cocarry simulate` (unclamped targets pass the safety layer bit for bit)."""
    from cocarry.system import load_scenario, run_scenario, scenarios_dir

    path = scenarios_dir() / scenario_file
    if duration is not None:
        short = tmp_path / scenario_file
        short.write_text(f"duration = {duration}\n" + path.read_text())
        path = short
    ref = run_scenario(load_scenario(path)).metrics
    rc = main(["run", "--dry-run", "--no-realtime", "--scenario", str(path), "--out",
               str(tmp_path / "dry"), "--no-plots", "--quiet"])
    got = json.loads((tmp_path / "dry" / "metrics.json").read_text())
    assert rc == 0, got["dry_run"]["stop_reason"]
    assert got["dry_run"]["n_commands_clamped"] == 0
    compared = 0
    for key, val in ref.items():
        if key in TIMING_METRICS:
            continue
        if isinstance(val, float):
            assert got[key] == pytest.approx(val, rel=1e-9, abs=1e-12), key
        else:
            assert got[key] == val, key
        compared += 1
    assert compared >= 8


@pytest.mark.parametrize("scenario_file, duration", [("push_and_stop.toml", 1.0),
                                                      ("thesis_ch6.toml", 2.0)])
def test_dry_run_gives_the_metrics_of_simulate(tmp_path, scenario_file, duration):
    _compare_dry_run_with_simulate(tmp_path, scenario_file, duration)


@pytest.mark.slow
def test_dry_run_of_full_thesis_ch6_gives_the_metrics_of_simulate(tmp_path):
    _compare_dry_run_with_simulate(tmp_path, "thesis_ch6.toml", None)


def test_run_help_documents_safety(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for phrase in ("servoStop", "stopScript", "protective", "stale", "watchdog", "--dry-run",
                   "payload", "Exit status"):
        assert phrase in text


def test_run_refuses_the_ground_truth_oracle_on_the_robot(fake_robot, tmp_path, capsys):
    from cocarry.system import scenarios_dir

    text = (scenarios_dir() / "push_and_stop.toml").read_text()
    scen = tmp_path / "oracle.toml"
    scen.write_text(text.replace("[predictor]", '[predictor]\nuse = "rates"', 1)
                    .replace('name = "none"', 'name = "oracle"'))
    rc = main(["run", "--robot", "192.0.2.1", "--scenario", str(scen), "--duration", "0.1",
               "--yes", "--quiet"])
    assert rc == 2 and "oracle" in capsys.readouterr().err
    assert fake_robot.calls == []


def test_a_real_time_dry_run_in_a_fresh_process_keeps_the_cycle_time_rules(tmp_path):
    # default rules (20 ms per cycle): the simulated robot's compiled functions used to load
    # from the cache in the first timed cycle (27 ms), which stopped every real-time dry run
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "cocarry", "run", "--dry-run", "--scenario",
                        "push-and-stop", "--duration", "1", "--no-plots", "--quiet", "--out",
                        str(tmp_path / "dry")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    got = json.loads((tmp_path / "dry" / "metrics.json").read_text())
    assert got["dry_run"]["n_cycles"] == 500
