"""``--rerun`` on the real-robot commands (``run --robot``, ``record``) against the fake robot:
the recording is written after the loop from its log, read back with Rerun's own reader."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cocarry.cli import main

pytest.importorskip("rerun")


def _rows(path) -> dict[str, int]:
    """entity -> number of time points (temporal rows) in the recording."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    for c in RrdReader(path).stream().to_chunks():
        rows.setdefault(c.entity_path, 0)
        if not c.is_static:
            rows[c.entity_path] += c.num_rows
    return rows


def test_run_on_the_robot_writes_a_recording_after_the_loop(fake_robot, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--robot", "192.0.2.1", "--scenario", "push-and-stop", "--duration",
                 "0.2", "--yes", "--out", str(out), "--quiet", "--rerun"]) == 0
    assert "rerun recording ->" in capsys.readouterr().out
    rows = _rows(out / "recording.rrd")
    with np.load(out / "signals.npz") as z:
        n = len(z["t"])
        keys = [k for k in z.files if k != "t"]
    assert n == 100
    # every entry of the robot's log, at every cycle; those of no figure under /signals/other
    for k in ("robot_t", "qd", "cmd_p", "cmd_q"):
        assert rows[f"/signals/other/{k}"] == n
    assert sum(1 for e in rows if e.startswith("/signals/") and rows[e] == n) >= len(keys)
    assert rows["/tf/elbow_joint"] == 11 and rows["/tf/tcp_actual"] == 11   # every 10th + last
    assert "/ur10e/visual_geometries/object/geom_0" in rows      # the scenario's object
    # the run folder's run.json lists the recording (a reused folder loses it first)
    assert "recording.rrd" in json.loads((out / "run.json").read_text())["files"]


def test_record_writes_a_recording_per_save(fake_robot, tmp_path):
    out = tmp_path / "rec.csv"
    assert main(["record", "--robot", "192.0.2.1", "--out", str(out), "--duration", "0.2",
                 "--rerun"]) == 0
    rows = _rows(tmp_path / "rec.rrd")
    assert rows["/signals/fig6_3_pd_joints/q"] == 100
    assert rows["/signals/other/qd"] == 100 and rows["/signals/other/wrench_tcp"] == 100
    assert rows["/tf/wrist_3_joint"] == 11
    assert not any("/object/" in e for e in rows)    # no scenario: the bare UR10e
