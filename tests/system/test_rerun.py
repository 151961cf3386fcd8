"""Rerun recordings (cocarry.system.rerun_log), read back with Rerun's own reader
(``rerun.chunk.RrdReader``) and checked against the run's log and MuJoCo's forward kinematics."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cocarry.cli import main
from cocarry.core.log import COLUMNS
from cocarry.system.plots import FIGURE_SIGNALS, FIGURES

SCENARIO = "push-and-stop"      # 3 s: 1500 samples, the robot moves 0.3 m and stops


def _read(path: Path) -> dict[str, dict]:
    """entity -> {"static": {component: pylist}, "time": ns (m,), component: numpy rows}."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    out: dict[str, dict] = {}
    temporal: dict[str, list] = {}
    for c in RrdReader(path).stream().to_chunks():
        rb = c.to_record_batch()
        e = out.setdefault(c.entity_path, {"static": {}})
        if c.is_static:
            for name in rb.schema.names:
                if ":" in name:
                    e["static"][name] = rb.column(name).to_pylist()
        else:
            temporal.setdefault(c.entity_path, []).append(rb)
    for ent, batches in temporal.items():
        t = np.concatenate([b.column("time").cast(pa.int64()).to_numpy() for b in batches])
        order = np.argsort(t, kind="stable")
        e = out[ent]
        e["time"] = t[order]
        for name in batches[0].schema.names:
            if ":" not in name:
                continue
            rows = [r for b in batches for r in b.column(name).to_pylist()]
            e[name] = [rows[i] for i in order]
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    pytest.importorskip("rerun")
    d = tmp_path_factory.mktemp("rerun")
    rrd = d / "run.rrd"
    # the contract for outside checks
    assert main(["simulate", "--scenario", SCENARIO, "--no-plots", "--no-csv", "--quiet",
                 "--out", str(d / "run"), "--rerun", str(rrd)]) == 0
    with np.load(d / "run" / "signals.npz") as z:
        log = {k: z[k] for k in z.files}
    scen = json.loads((d / "run" / "scenario.json").read_text())
    return d, rrd, log, scen, _read(rrd)


def test_every_figure_has_its_signals_and_every_logged_entry_a_figure():
    assert set(FIGURE_SIGNALS) == {Path(f).stem for f in FIGURES}
    grouped = [k for keys in FIGURE_SIGNALS.values() for k in keys]
    assert sorted(grouped) == sorted(COLUMNS)          # each entry in exactly one group


def test_every_signal_is_in_the_file_at_every_sample(recorded):
    _, _, log, _, ents = recorded
    t_ns = np.round(log["t"] * 1e9).astype(np.int64)
    groups = {k: g for g, keys in FIGURE_SIGNALS.items() for k in keys}
    for key, arr in log.items():
        if key == "t":
            continue
        e = ents[f"/signals/{groups[key]}/{key}"]
        assert e["static"]["SeriesLines:names"][0] == list(COLUMNS[key])
        np.testing.assert_array_equal(e["time"], t_ns)
        vals = np.array(e["Scalars:scalars"], dtype=float)
        np.testing.assert_array_equal(vals, arr.reshape(len(arr), -1))
    # derived: the distance intended - actual hand, the TCP speed
    err = np.array(ents["/signals/intention_vs_robot/tracking_error"]["Scalars:scalars"])[:, 0]
    np.testing.assert_allclose(err, np.linalg.norm(log["hand_intended"] - log["hand"], axis=1))
    assert len(ents["/signals/energy_tank/tcp_speed"]["time"]) == len(log["t"])


def _quat_xyzw_to_mat(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_robot_poses_in_the_file_are_mujocos_forward_kinematics_of_the_logged_joints(recorded):
    """Compose the file's frame graph (static transforms of the MJCF + the per-time joint
    transforms) and compare every body's world pose with MuJoCo's own ``mj_kinematics`` of the
    scene model at the logged joint angles (float32 in the file: 1e-5)."""
    from cocarry.robot import ur10e_model as um
    from cocarry.system.rerun_log import SCENE_EVERY
    from cocarry.system.scenario import scenario_from_dict
    from cocarry.system.scene import build_scene, spec_of

    _, _, log, scen, ents = recorded
    n = len(log["t"])
    idx = np.arange(0, n, SCENE_EVERY)
    idx = idx if idx[-1] == n - 1 else np.append(idx, n - 1)
    static = {}
    st = ents["/tf_static"]["static"]
    for p, c, q, tr in zip(st["Transform3D:parent_frame"], st["Transform3D:child_frame"],
                           st["Transform3D:quaternion"], st["Transform3D:translation"],
                           strict=True):
        static[c[0]] = (p[0], np.array(tr[0]), _quat_xyzw_to_mat(q[0]))
    moving = {}
    for jn in um.JOINT_NAMES:
        e = ents[f"/tf/{jn}"]
        np.testing.assert_array_equal(e["time"], np.round(log["t"][idx] * 1e9).astype(np.int64))
        moving[e["Transform3D:child_frame"][0][0]] = (
            e["Transform3D:parent_frame"][0][0], np.array(e["Transform3D:translation"])[:, 0],
            np.array(e["Transform3D:quaternion"])[:, 0])
    assert len(moving) == 6

    model = build_scene(spec_of(scenario_from_dict(scen, check_components=False)))
    data = mujoco.MjData(model)
    bodies = [f"{b}_link" for b in um.LINK_NAMES] + ["flange", "object", "hand"]
    worst = 0.0
    for k in idx[:: max(1, len(idx) // 40)]:       # ~40 instants over the run
        row = int(np.searchsorted(idx, k))
        data.qpos[:6] = log["q"][k]
        mujoco.mj_kinematics(model, data)

        def world(frame, row=row):
            if frame == "world":
                return np.zeros(3), np.eye(3)
            if frame in moving:
                parent, tr, q = moving[frame]
                p, R = tr[row], _quat_xyzw_to_mat(q[row])
            else:
                parent, p, R = static[frame]
            pp, pR = world(parent)
            return pp + pR @ p, pR @ R

        for b in bodies:
            p, R = world(b)
            bid = model.body(b).id
            worst = max(worst, float(np.abs(p - data.xpos[bid]).max()),
                        float(np.abs(R - data.xmat[bid].reshape(3, 3)).max()))
    assert worst < 1e-5, worst
    # the joints really moved in this run (the comparison is not of a frozen robot)
    assert np.ptp(log["q"], axis=0).max() > 0.1


def test_scene_entities_and_their_decimation(recorded):
    from cocarry.system.rerun_log import SCENE_EVERY

    _, _, log, _, ents = recorded
    n = len(log["t"])
    m = len(range(0, n, SCENE_EVERY)) + (0 if (n - 1) % SCENE_EVERY == 0 else 1)
    for ent in ("/world/human/figure", "/world/human/hand", "/world/forces/human",
                "/world/forces/measured", "/tf/tcp_actual", "/tf/tcp_compliant",
                "/world/tcp/desired", "/world/human/intended_hand"):
        assert len(ents[ent]["time"]) == m, ent
    for ent in ("/world/human/intended_path", "/world/tcp/actual", "/world/tcp/compliant"):
        assert ent in ents
    geoms = [e for e in ents if e.startswith("/ur10e/visual_geometries/")]
    for body in ("shoulder_link", "wrist_3_link", "object", "hand"):
        assert any(f"/{body}/" in g for g in geoms), body
    # the actual TCP pose is the logged one, quaternion [w,x,y,z] -> Rerun's [x,y,z,w]
    e = ents["/tf/tcp_actual"]
    k = np.searchsorted(np.round(log["t"] * 1e9).astype(np.int64), e["time"])
    np.testing.assert_allclose(np.array(e["Transform3D:translation"])[:, 0], log["tcp"][k],
                               atol=1e-6)
    qw = log["tcp_quat"][k]
    np.testing.assert_allclose(np.array(e["Transform3D:quaternion"])[:, 0],
                               np.column_stack([qw[:, 1:], qw[:, 0]]), atol=1e-6)
    # the human's hand is at the end of the figure's arm; the force arrow starts at the hand
    strips = np.array(ents["/world/human/figure"]["LineStrips3D:strips"])[:, 0]
    np.testing.assert_allclose(strips[:, -1], log["hand"][k], atol=1e-6)
    np.testing.assert_allclose(np.array(ents["/world/forces/human"]["Arrows3D:origins"])[:, 0],
                               log["hand"][k], atol=1e-6)


def test_view_converts_a_run_folder(recorded, capsys):
    d, _, log, _, _ = recorded
    assert main(["view", str(d / "run"), "--no-spawn", "--scene-every", "50"]) == 0
    ents = _read(d / "run" / "recording.rrd")
    n = len(log["t"])
    assert len(ents["/signals/human_force/human_force"]["time"]) == n
    assert len(ents["/tf/elbow_joint"]["time"]) == len(range(0, n, 50)) + 1
    assert "rerun " in capsys.readouterr().out


def test_view_rejects_bad_run_folders(tmp_path, capsys):
    pytest.importorskip("rerun")
    assert main(["view", str(tmp_path / "nope")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["view", str(tmp_path)]) == 2
    assert "no signals.npz" in capsys.readouterr().err
    np.savez(tmp_path / "signals.npz", t=np.arange(5) * 0.002, q=np.zeros((4, 6)))
    assert main(["view", str(tmp_path), "--no-spawn"]) == 2
    err = capsys.readouterr().err
    assert "'q' has shape (4, 6), expected (5, k)" in err and len(err.strip().splitlines()) == 1
    np.savez(tmp_path / "signals.npz", t=np.zeros(5), q=np.zeros((5, 6)))
    assert main(["view", str(tmp_path), "--no-spawn"]) == 2
    assert "strictly increasing" in capsys.readouterr().err


def test_without_rerun_a_one_line_error_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)     # import rerun -> ImportError
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'cocarry[view]'" in err
    # checked before the run starts: no run folder is written
    assert main(["simulate", "--scenario", SCENARIO, "--quiet", "--out", str(tmp_path / "r"),
                 "--rerun"]) == 2
    assert "pip install 'cocarry[view]'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_viewer_that_cannot_open_is_a_one_line_error_and_the_file_stays(recorded, tmp_path,
                                                                          monkeypatch, capsys):
    d = recorded[0]
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "rerun").write_text("#!/bin/sh\necho 'Error: no display here' >&2\nexit 1\n")
    (fake / "rerun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake}:/usr/bin:/bin")
    out = tmp_path / "v.rrd"
    assert main(["view", str(d / "run"), "--spawn", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "exited at once" in err and "no display here" in err
    assert out.stat().st_size > 0 and not list(tmp_path.glob(".v.rrd.*"))


def test_view_of_an_older_run_whose_scenario_no_longer_validates(recorded, tmp_path):
    import shutil

    d = recorded[0]
    old = tmp_path / "old"
    shutil.copytree(d / "run", old)
    scen = json.loads((old / "scenario.json").read_text())
    scen["retired_table"] = {"gain": 1.0}          # unknown today: the scenario is rejected
    scen["object"]["length"] = 0.8
    (old / "scenario.json").write_text(json.dumps(scen))
    assert main(["view", str(old), "--no-spawn"]) == 0
    ents = _read(old / "recording.rrd")
    # the scene still has the run's object, with its length
    lengths = ents["/ur10e/visual_geometries/object/geom_0"]["static"]["Cylinders3D:lengths"]
    assert [v for v in lengths if v] == [[pytest.approx(0.8)]]


def test_checking_the_option_does_not_load_rerun_before_the_loop():
    """--rerun is checked before a run starts without importing Rerun (whose import starts
    threads of its own); it is imported only to write the recording, after the loop."""
    import subprocess

    pytest.importorskip("rerun")
    code = ("import argparse, sys\n"
            "from cocarry.system.rerun_log import add_rerun_arguments, target_from_args\n"
            "p = argparse.ArgumentParser(); add_rerun_arguments(p)\n"
            "t = target_from_args(p.parse_args(['--rerun', 'x.rrd']), None)\n"
            "print(t.path, 'rerun' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["x.rrd", "False"]
