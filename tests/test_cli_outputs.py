"""Outputs, errors and interrupts across the CLI (issue: nothing half-written, every failure one
line). Each case of the issue has a test here; the CLI runs in-process (``main([...])``) on a
0.2 s scenario, except where a real signal or a fresh interpreter is the point."""

from __future__ import annotations

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cocarry.cli import EXIT_STATUS, main
from cocarry.outputs import RunFolder, atomic_path, json_text, write_json, write_text

REPO = Path(__file__).resolve().parents[1]
TINY = 'name = "tiny"\nduration = 0.2\n[sensor]\nnoise = false\n'


def strict_load(path):
    """``json.loads`` that refuses NaN / Infinity (what other languages' parsers do)."""
    def refuse(name):
        raise ValueError(f"{path}: non-standard JSON constant {name}")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def one_line(capsys, prefix):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(prefix), err
    return err


def hidden_partials(folder):
    return [p for p in Path(folder).rglob(".*") if ".partial" in p.name]


# ------------------------------------------------------------------ the output helper itself
def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    p = tmp_path / "a.json"
    write_text(p, "old\n")
    with pytest.raises(KeyboardInterrupt), atomic_path(p) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert p.read_text() == "old\n" and hidden_partials(tmp_path) == []
    write_json(p, {"x": 1})
    assert strict_load(p) == {"x": 1} and hidden_partials(tmp_path) == []


def test_strict_json_writes_null_and_says_where():
    text = json_text({"a": float("nan"), "b": [1.0, np.inf], "c": {"d": np.float32(-np.inf)},
                      "e": np.arange(2)})
    d = json.loads(text, parse_constant=lambda c: pytest.fail(c))
    assert d["a"] is None and d["b"] == [1.0, None] and d["c"]["d"] is None
    assert d["e"] == [0, 1]
    assert d["non_finite"] == ["a", "b[1]", "c.d"]


def test_a_device_is_written_in_place_not_replaced(tmp_path):
    if not Path("/dev/null").exists():
        pytest.skip("no /dev/null")
    write_text("/dev/null", "x")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_every_exit_status_is_documented():
    doc = (REPO / "docs" / "cli.md").read_text()
    for code, meaning in EXIT_STATUS.items():
        assert f"| {code} | {meaning} |" in doc, code


# ------------------------------------------------------------------ outputs that cannot be made
@pytest.mark.parametrize("make_argv", [
    lambda f, s: ["simulate", "--scenario", s, "--out", f, "--quiet"],
    lambda f, s: ["simulate", "--scenario", s, "--out", f + "/sub", "--quiet"],
    lambda f, s: ["simulate", "--scenario", s, "--out", "/dev/null", "--quiet"],
    lambda f, s: ["simulate", "--scenario", s, "--json", f + "/m.json", "--quiet",
                  "--out", str(Path(f).parent / "r")],
    lambda f, s: ["dataset", "--n", "2", "--out", f + "/x.npz"],
    lambda f, s: ["trajectory", "mjt1", "--out", f + "/x.csv"],
    lambda f, s: ["human", "--out", f + "/h", "--duration", "1"],
], ids=["out-is-a-file", "out-below-a-file", "out-dev-null", "json-below-a-file",
        "dataset-below-a-file", "trajectory-below-a-file", "human-below-a-file"])
def test_unusable_outputs_fail_at_once_with_one_line_and_status_4(tmp_path, tiny, capsys,
                                                                   monkeypatch, make_argv):
    import cocarry.system.runner as runner

    f = tmp_path / "afile"
    f.write_text("keep\n")
    # refused before the long work: the simulation must not even start
    monkeypatch.setattr(runner, "build_run", lambda *a: pytest.fail("simulated before "
                                                                    "checking the output"))
    assert main(make_argv(str(f), str(tiny))) == 4
    one_line(capsys, "cocarry ")
    assert f.read_text() == "keep\n"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_dev_full_is_a_one_line_error_and_stays_a_device(tmp_path, tiny, capsys):
    assert main(["trajectory", "mjt1", "--out", "/dev/full"]) == 4
    assert "No space left on device" in one_line(capsys, "cocarry trajectory: error:")
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", str(tiny), "--out", str(out), "--json", "/dev/full",
                 "--quiet", "--no-plots"]) == 4
    assert "No space left" in one_line(capsys, "cocarry simulate: error: cannot write /dev/full")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    run = strict_load(out / "run.json")
    assert run["status"] == "failed" and "No space left" in run["reason"]


# ------------------------------------------------------------------ full disk
def test_full_disk_leaves_nothing_that_looks_complete(tmp_path, tiny, capsys, monkeypatch):
    out = tmp_path / "run"

    def savetxt_until_full(fname, *args, **kw):
        with open(fname, "w") as fh:
            fh.write("t,tcp_x\n0.002,0.5")      # cut mid-number, as on the full disk
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savetxt", savetxt_until_full)
    assert main(["simulate", "--scenario", str(tiny), "--out", str(out), "--quiet"]) == 4
    assert "No space left on device" in one_line(capsys, "cocarry simulate: error: cannot "
                                                 "write")
    names = {p.name for p in out.iterdir()}
    assert "signals.csv" not in names and "metrics.json" not in names
    assert hidden_partials(out) == []
    run = strict_load(out / "run.json")
    assert run["status"] == "failed" and "No space left on device" in run["reason"]


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                           capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


@pytest.mark.parametrize("size", ["48k", "160k"])
def test_a_real_full_tmpfs_leaves_only_complete_files(tmp_path, tiny, capsys, size):
    """A small file system that the run folder fills part-way (48 KB: signals.csv, 60 KB, does
    not fit; 160 KB: the figures do not): every file left is complete and run.json does not say
    complete."""
    from matplotlib.image import imread

    from cocarry.trajectories import read_csv

    mnt = tmp_path / "small"
    if not _tmpfs(mnt, size):
        pytest.skip("cannot mount a tmpfs here (not root, or no CAP_SYS_ADMIN)")
    try:
        rc = main(["simulate", "--scenario", str(tiny), "--out", str(mnt / "run"), "--quiet"])
        err = capsys.readouterr().err.strip()
        assert rc == 4 and len(err.splitlines()) == 1 and "No space left on device" in err
        run = mnt / "run"
        assert hidden_partials(run) == []
        left = sorted(p.name for p in run.iterdir())
        assert "metrics.json" not in left
        for name in left:
            p = run / name
            if name.endswith(".json"):
                strict_load(p)
            elif name.endswith(".npz"):
                assert len(np.load(p)["t"]) == 100
            elif name.endswith(".csv"):
                assert read_csv(p).n_samples == 100
            elif name.endswith(".png"):
                assert imread(p).ndim == 3
        if "run.json" in left:
            assert strict_load(run / "run.json")["status"] in ("running", "failed")
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True, timeout=30)


# ------------------------------------------------------------------ reused run folders
def test_a_reused_run_folder_holds_only_the_new_run(tmp_path, tiny):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", str(tiny), "--out", str(out), "--quiet"]) == 0
    assert (out / "signals.csv").exists() and (out / "human_force.png").exists()
    (out / "notes.txt").write_text("mine\n")
    assert main(["simulate", "--scenario", str(tiny), "--out", str(out), "--quiet",
                 "--no-plots", "--no-csv"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"metrics.json", "scenario.json", "signals.npz", "run.json", "notes.txt"}
    run = strict_load(out / "run.json")
    assert run["status"] == "complete" and run["reason"] == ""
    assert sorted(run["files"]) == ["metrics.json", "scenario.json", "signals.npz"]
    assert "--no-plots" in run["command"] and run["started"] <= run["finished"]


def test_a_folder_of_an_older_version_is_cleaned_by_name(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    for n in ("metrics.json", "impedance.png", "keep.txt"):
        (out / n).write_text("old")
    (out / ".signals.csv.x1.partial.csv").write_text("half")
    with RunFolder(out, artefacts=("metrics.json", "impedance.png")) as folder:
        write_text(folder.file("metrics.json"), "{}")
    assert {p.name for p in out.iterdir()} == {"metrics.json", "keep.txt", "run.json"}
    assert strict_load(out / "run.json")["files"] == ["metrics.json"]


def test_run_json_cannot_delete_outside_its_folder(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (out / "run.json").write_text(json.dumps({"files": ["../victim.txt", str(victim)]}))
    with RunFolder(out):
        pass
    assert victim.read_text() == "keep"


# ------------------------------------------------------------------ interrupts
def test_ctrl_c_while_figures_are_written_marks_the_folder_interrupted(tmp_path, tiny, capsys,
                                                                      monkeypatch):
    import cocarry.system.plots as plots

    def plot_then_ctrl_c(result, out):
        from cocarry.plotting import plt, save

        save(plt.figure(), Path(out) / "fig6_1_compliant_pose.png")
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "plot_run", plot_then_ctrl_c)
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", str(tiny), "--out", str(out), "--quiet"]) == 130
    assert one_line(capsys, "cocarry simulate: interrupted")
    run = strict_load(out / "run.json")
    assert run["status"] == "interrupted" and "SIGINT" in run["reason"]
    assert "fig6_1_compliant_pose.png" in run["files"] and not (out / "metrics.json").exists()


def test_ctrl_c_during_start_up_is_one_line_130(monkeypatch, capsys):
    import cocarry.cli as cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_command_modules", interrupted)
    assert main(["simulate", "--help"]) == 130
    one_line(capsys, "cocarry: interrupted")


def _cocarry(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "MPLBACKEND": "Agg"}
    return subprocess.Popen([sys.executable, "-m", "cocarry", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def test_sigint_during_the_imports_exits_130_without_a_traceback(tiny):
    # SIGINT 0.8 s after the start lands in the imports of the commands (numpy, scipy, mujoco,
    # numba, matplotlib: 1.5-4 s on the 2-core CI machine); later would still be 130
    p = _cocarry("simulate", "--scenario", str(tiny), "--quiet", "--out", str(tiny.parent / "r"))
    time.sleep(0.8)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == [
        err.strip().splitlines()[-1]] and "interrupted" in err


def test_sigterm_on_simulate_is_handled_like_ctrl_c(tmp_path):
    scen = tmp_path / "long.toml"
    scen.write_text('name = "long"\nduration = 600\n[sensor]\nnoise = false\n')
    out = tmp_path / "run"
    p = _cocarry("simulate", "--scenario", str(scen), "--quiet", "--out", str(out))
    t0 = time.time()
    while not (out / "run.json").exists() and time.time() - t0 < 240 and p.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "cocarry simulate: interrupted by SIGTERM"
    run = strict_load(out / "run.json")
    assert run["status"] == "interrupted" and run["reason"] == "interrupted by SIGTERM"


# ------------------------------------------------------------------ one error path
def test_a_bug_is_status_70_and_debug_shows_the_traceback(monkeypatch, capsys, tmp_path):
    import cocarry.cli.commands.trajectory as traj

    def broken(args):
        raise TypeError("unsupported operand")

    monkeypatch.setattr(traj, "run", broken)
    argv = ["trajectory", "mjt1", "--out", str(tmp_path / "x.csv")]
    assert main(argv) == 70
    err = one_line(capsys, "cocarry trajectory: internal error")
    assert "TypeError: unsupported operand" in err and "--debug" in err
    assert main(["--debug", *argv]) == 70
    assert "Traceback" in capsys.readouterr().err
    assert main([*argv, "--debug"]) == 70
    assert "Traceback" in capsys.readouterr().err
    monkeypatch.setenv("COCARRY_DEBUG", "1")
    assert main(argv) == 70
    assert "Traceback" in capsys.readouterr().err


def test_an_os_error_reading_is_one_line(tmp_path, capsys):
    d = tmp_path / "dir.csv"
    d.mkdir()
    assert main(["plot", str(d), "--out", str(tmp_path / "x.png")]) == 2
    one_line(capsys, "cocarry plot: error:")


# ------------------------------------------------------------------ inputs
def _csv(path, header, rows, bom=False):
    text = ",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                              for r in rows) + "\n"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return path


def test_a_utf8_bom_is_accepted_in_csv_and_toml(tmp_path):
    from cocarry.system import load_scenario
    from cocarry.trajectories import read_csv, read_trajectory

    rows = [[k * 0.002, 0.1 * k, 0, 0] for k in range(5)]
    tr = read_csv(_csv(tmp_path / "b.csv", ["t", "x", "y", "z"], rows, bom=True))
    assert tr.n_samples == 5 and tr.position[4, 0] == pytest.approx(0.4)
    assert read_trajectory(tmp_path / "b.csv").n_samples == 5
    p = tmp_path / "b.toml"
    p.write_bytes(b"\xef\xbb\xbf" + TINY.encode())
    assert load_scenario(p).name == "tiny"


def test_a_non_finite_pose_value_names_its_column(tmp_path):
    from cocarry.errors import DataFormatError
    from cocarry.trajectories import read_csv, read_thesis_recording
    from cocarry.trajectories.trajectory import THESIS_COLUMNS

    rows = [[0, 0, 0, 0], [0.002, 0, float("inf"), 0]]
    with pytest.raises(DataFormatError, match=r"column 'y', data row 2"):
        read_csv(_csv(tmp_path / "n.csv", ["t", "x", "y", "z"], rows))
    good = [0.5, 0, 0.4, 0.1, 0.2, 0.3, 1, 2, 3, 0, 0, 0, 0, 0, 0]
    bad = list(good)
    bad[4] = 1e300
    p = _csv(tmp_path / "th.csv", THESIS_COLUMNS, [good, bad, good])
    with pytest.raises(DataFormatError, match=r"rotation vector \(columns ori_x, ori_y, ori_z\) "
                                              r"in data row 2") as exc:
        read_thesis_recording(p, 50.0)
    assert "force" not in str(exc.value)
    bad[4], bad[7] = 0.2, float("nan")
    with pytest.raises(DataFormatError, match=r"column 'f_y', data row 2"):
        read_thesis_recording(_csv(tmp_path / "th2.csv", THESIS_COLUMNS, [good, bad]), 50.0)


@pytest.mark.parametrize("text, words", [
    ("", "sets nothing"),
    ("duration = 1e-9", "fewer than 10 control periods"),
    ("duration = 601", "duration: must be <= 600"),
    ("[predictor]\nname = \"cv\"\nhorizon = 100000000", "predictor.horizon: must be <= 5000"),
    ("[robot]\nsubsteps = 100000", "robot.substeps: must be <= 100"),
    ("dt = 1e-7", "dt: 1e-07 s is finer"),
    ("[trajectory]\nwaypoints = [[0,0,0],[0.1,0,0]]\ntimes = [0, 1e9]", "would last 1e+09 s"),
    ("[trajectory]\nwaypoints = [[0,0,0],[1e300,0,0]]\ntimes = [0, 1]", "path reaches"),
    ("[trajectory]\nscale = 1e300", "trajectory.scale: must be <= 10"),
    ("[guard]\nstep_window = 1e6", "guard.step_window: must be <= 1"),
])
def test_absurd_scenarios_are_refused_with_the_reason(tmp_path, capsys, text, words):
    p = tmp_path / "s.toml"
    p.write_text(text)
    assert main(["simulate", "--scenario", str(p), "--out", str(tmp_path / "r")]) == 2
    assert words in one_line(capsys, f"cocarry simulate: error: {p}")
    assert not (tmp_path / "r").exists()


def test_the_shipped_scenarios_are_within_the_bounds():
    from cocarry.system import builtin_names, builtin_scenario

    for name in builtin_names():
        assert builtin_scenario(name).duration <= 600


# ------------------------------------------------------------------ strict JSON everywhere
def test_predict_on_huge_values_writes_strict_json(tmp_path):
    from cocarry.trajectories import preset

    m = preset("mjt1").sample(100)
    rows = np.column_stack([m.t, 1e300 * m.position, 1e300 * m.acceleration])
    src = _csv(tmp_path / "big.csv", ["t", "x", "y", "z", "fx", "fy", "fz"], rows)
    out = tmp_path / "p.json"
    assert main(["predict", "--input", str(src), "--method", "arx", "--horizon", "10",
                 "--json", str(out)]) == 0
    d = strict_load(out)
    assert set(d["axes"]) == {"x", "y", "z"} and isinstance(d["diverged"], bool)
    for ax in "xyz":
        for v in d["axes"][ax].values():
            assert v is None or np.isfinite(v)


def test_every_json_the_cli_writes_parses_strictly(tmp_path, tiny, monkeypatch):
    """predict, estimate, simulate, bench, run --dry-run, experiment (and human): every JSON
    file they write, parsed with NaN/Infinity refused."""
    monkeypatch.chdir(tmp_path)
    csv = tmp_path / "h" / "human.csv"
    cmds = [
        ["human", "--out", "h", "--duration", "2", "--onset", "0.5", "--move-time", "1"],
        ["predict", "--input", str(csv), "--method", "arx", "--horizon", "10", "--json",
         "predict.json"],
        ["predict", "--input", str(csv), "--method", "arx-thesis", "--horizon", "50",
         "--protocol", "thesis", "--json", "predict_thesis.json"],
        ["estimate", "--input", str(csv), "--method", "online", "--json", "estimate.json"],
        ["simulate", "--scenario", str(tiny), "--out", "sim", "--json", "sim.json", "--quiet",
         "--no-plots"],
        ["bench", "--scenario", str(tiny), "--repeat", "1", "--json", "bench.json"],
        ["run", "--dry-run", "--scenario", str(tiny), "--out", "dry", "--no-realtime",
         "--quiet", "--no-plots"],
        ["experiment", "impedance", "--humans", "1", "--quick", "--shared",
         str(tmp_path / "none"), "--out", "exp"],
    ]
    for argv in cmds:
        assert main(argv) in (0, 1), argv
    files = sorted(tmp_path.rglob("*.json"))
    names = {p.relative_to(tmp_path).as_posix() for p in files}
    assert {"predict.json", "predict_thesis.json", "estimate.json", "sim.json",
            "sim/metrics.json", "sim/run.json", "bench.json", "dry/metrics.json",
            "dry/run.json", "exp/results.json", "h/truth.json"} <= names
    for p in files:
        strict_load(p)


def test_in_process_main_returns_after_an_abandoned_robot_connection(monkeypatch, tmp_path):
    """``main([...])`` called in-process must return its status even when an earlier robot test
    left ur_rtde objects behind (the console command then ends with ``os._exit``, which would
    end the whole test run here, with status 0 and no summary)."""
    from cocarry.robot import rtde_calls

    fake = type("RTDEControlInterface", (), {"__module__": "rtde_control"})()
    monkeypatch.setattr(rtde_calls, "_ABANDONED", [fake])
    assert main(["trajectory", "mjt1", "--out", str(tmp_path / "x.csv")]) == 0
