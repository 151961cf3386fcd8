"""``cocarry record`` against the fake robot."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.trajectories import read_trajectory


def test_record_duration_saves_all_signals(fake_robot, tmp_path, capsys):
    fake_robot.qd[:] = 0.1
    fake_robot.wrench[:] = [0, 0, 0, 0, 0, 0]
    out = tmp_path / "rec.csv"
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "0.2"]) == 0
    traj = read_trajectory(out)
    # 100 cycles at 2 ms; the timestamps come from the controller
    assert traj.n_samples == 100
    np.testing.assert_allclose(np.diff(traj.t), 0.002, atol=1e-9)
    for col in ("qd1", "fx_tcp", "tz_tcp", "rx", "t_robot"):
        assert col in traj.extras
    assert traj.joints is not None and traj.orientation is not None
    calls = [c[1] for c in fake_robot.calls]
    # sensor zeroed before free drive, free drive ended and the robot stopped at the end
    assert calls.index("zeroFtSensor") < calls.index("teachMode") < calls.index("endTeachMode")
    assert calls[-4:-2] == ["servoStop", "stopScript"]
    assert "servoL" not in calls  # the recorder never commands motion
    meta = json.loads((tmp_path / "rec.csv.json").read_text())
    assert meta["n_samples"] == 100 and meta["robot"] == "192.0.2.1"


def test_record_tcp_frame_force_matches_rotation(fake_robot, tmp_path):
    # TCP pointing down (rotation pi about y): a base-frame +x force is -x in the TCP frame
    zero = fake_robot.wrench.copy()
    out = tmp_path / "rec.csv"

    orig = type(fake_robot).step

    def step(self):
        orig(self)
        self.wrench = zero + [5.0, 0, 2.0, 0, 0, 0]

    fake_robot.step = step.__get__(fake_robot)
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "0.05"]) == 0
    traj = read_trajectory(out)
    np.testing.assert_allclose(traj.force[-1], [5, 0, 2], atol=1e-9)
    np.testing.assert_allclose([traj.extras["fx_tcp"][-1], traj.extras["fz_tcp"][-1]], [-5, -2],
                               atol=1e-9)


def test_record_thesis_format_round_trip(fake_robot, tmp_path):
    out = tmp_path / "physical_traj_1.csv"
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "0.04",
                 "--format", "thesis"]) == 0
    traj = read_trajectory(out, fmt="thesis", rate=500)
    assert traj.n_samples == 20
    np.testing.assert_allclose(traj.position[0], [0.4, -0.2, 0.5])


def test_record_interactive_commands(fake_robot, tmp_path, monkeypatch):
    # commands are handled one per cycle; blank lines are one cycle each
    script = "f\nr\n" + "\n" * 30 + "r\ns\nf\nq\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(script))
    out = tmp_path / "rec.csv"
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out)]) == 0
    traj = read_trajectory(out)
    assert 25 <= traj.n_samples <= 40
    calls = [c[1] for c in fake_robot.calls]
    assert calls.count("teachMode") == 1 and calls.count("endTeachMode") == 1
    # zeroed at start and again right before free drive
    assert calls.count("zeroFtSensor") == 2
    assert calls[calls.index("teachMode") - 1] == "zeroFtSensor"
    assert "servoStop" in calls and "stopScript" in calls


def test_record_fault_stops_and_keeps_partial(fake_robot, tmp_path, capsys):
    fake_robot.inject("protective_stop", at_cycle=60)
    out = tmp_path / "rec.csv"
    rc = main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "1"])
    assert rc == 3
    err = capsys.readouterr().err
    assert "protective stop" in err
    assert not out.exists()
    partial = read_trajectory(tmp_path / "rec.partial.csv")
    assert partial.n_samples == 60
    stops = fake_robot.calls_named("servoStop")
    assert len(stops) == 1 and stops[0][0] == 60
    # free drive ended before servoStop
    calls = [c[1] for c in fake_robot.calls]
    assert calls.index("endTeachMode") < calls.index("servoStop")


@pytest.mark.parametrize("argv, message", [
    (["--robot", "", "--out", "x.csv"], "IP address"),
    (["--robot", "300.1.2.3", "--out", "x.csv"], "not a valid IP"),
    (["--robot", "192.0.2.1", "--out", "x.txt"], ".csv"),
    (["--robot", "192.0.2.1", "--out", "nodir/x.csv"], "does not exist"),
    (["--robot", "192.0.2.1", "--out", "x.csv", "--duration", "-1"], "--duration"),
    (["--robot", "192.0.2.1", "--out", "x.csv", "--force-limit", "150"], "sensor range"),
    (["--robot", "192.0.2.1", "--out", "x.csv", "--stale-cycles", "0"], "stale-cycles"),
    (["--robot", "192.0.2.1", "--out", "x.csv", "--free-axes", "1,1,2,0,0,0"], "--free-axes"),
])
def test_record_bad_arguments(fake_robot, tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(["record", *argv]) == 2
    assert message in capsys.readouterr().err
    assert fake_robot.calls == []  # refused before connecting


def test_record_refuses_to_overwrite(fake_robot, tmp_path, capsys):
    out = tmp_path / "rec.csv"
    out.write_text("keep\n")
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "0.1"]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "keep\n"


def test_record_help_documents_safety(capsys):
    with pytest.raises(SystemExit):
        main(["record", "--help"])
    text = capsys.readouterr().out
    for phrase in ("servoStop", "stopScript", "protective", "stale", "watchdog", "zeroFtSensor",
                   "base-frame", "TCP-frame"):
        assert phrase in text
