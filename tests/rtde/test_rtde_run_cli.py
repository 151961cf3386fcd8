"""``cocarry run`` on the fake robot and ``--dry-run`` on the simulation."""

from __future__ import annotations

import json
import time

import numpy as np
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
    assert rc == 0 and "payload compensation off" in capsys.readouterr().out
    assert len(fake_robot.calls_named("servoL")) == 50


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


def test_dry_run_gives_the_metrics_of_simulate(tmp_path):
    """Same scenario, same seed: the safety-wrapped real-robot loop on the simulation backend
    reproduces `cocarry simulate` (no clamping happens within the default limits, and unclamped
    targets pass the safety layer bit for bit)."""
    from cocarry.system import builtin_scenario, run_scenario

    scen = builtin_scenario(SCEN).replace(duration=1.0)
    path = tmp_path / "short.toml"
    src = (pytest.importorskip("cocarry.system").scenarios_dir() / "push_and_stop.toml")
    path.write_text("duration = 1.0\n" + src.read_text())
    ref = run_scenario(scen).metrics
    rc = main(["run", "--dry-run", "--no-realtime", "--scenario", str(path), "--out",
               str(tmp_path / "dry"), "--no-plots", "--quiet"])
    assert rc == 0
    got = json.loads((tmp_path / "dry" / "metrics.json").read_text())
    assert got["dry_run"]["n_cycles"] == 500 and got["dry_run"]["stop_reason"] == ""
    for key in ("rms_interaction_force", "peak_interaction_force", "rms_tracking_error",
                "max_tcp_speed", "rms_compliant_vs_tcp"):
        assert got[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    assert got["stable"] == ref["stable"]


def test_run_help_documents_safety(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for phrase in ("servoStop", "stopScript", "protective", "stale", "watchdog", "--dry-run",
                   "payload", "Exit status"):
        assert phrase in text


@pytest.mark.slow
def test_dry_run_of_thesis_ch6_follows_simulate_until_it_stops(tmp_path):
    """thesis ch. 6: the dry run's log equals `cocarry simulate`'s for every cycle it ran; if it
    ran to the end, the metrics agree too (at the time of writing it is stopped early by the
    wrist-torque rule, see docs/real_robot.md)."""
    from cocarry.system import builtin_scenario, run_scenario

    ref = run_scenario(builtin_scenario("thesis-ch6"))
    rc = main(["run", "--dry-run", "--no-realtime", "--scenario", "thesis-ch6", "--out",
               str(tmp_path / "dry"), "--no-plots", "--quiet"])
    got = np.load(tmp_path / "dry" / "signals.npz")
    n = len(got["t"])
    assert n > 100
    for key in ("tcp", "p_c", "human_force"):
        np.testing.assert_allclose(got[key], ref.log[key][:n], rtol=0, atol=1e-9)
    m = json.loads((tmp_path / "dry" / "metrics.json").read_text())
    if rc == 0:
        for key in ("rms_interaction_force", "rms_tracking_error", "max_tcp_speed"):
            assert m[key] == pytest.approx(ref.metrics[key], rel=1e-4), key
    else:
        assert rc == 3 and m["dry_run"]["stop_reason"]
