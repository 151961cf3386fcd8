import subprocess
import sys

import numpy as np
import pytest

from cocarry.cli import build_parser, main
from cocarry.trajectories import load_dataset, preset, read_csv

HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az,fx,fy,fz"


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    names = [a for a in parser._subparsers._group_actions[0].choices]
    assert {"trajectory", "dataset", "plot", "demo", "inspect", "experiment"} <= set(names)
    for name in names:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        assert "usage" in capsys.readouterr().out


def test_trajectory_preset_command(tmp_path):
    out = tmp_path / "m1.csv"
    assert main(["trajectory", "mjt1", "--out", str(out), "--mass", "2", "--rate", "100"]) == 0
    assert out.read_text().splitlines()[0] == HEADER
    tr = read_csv(out)
    assert tr.n_samples == 501 and tr.t[-1] == 5.0
    np.testing.assert_allclose(tr.force, 2 * tr.acceleration)
    np.testing.assert_allclose(tr.position, preset("mjt1").sample(100).position, atol=1e-15)


def test_trajectory_waypoint_command(tmp_path):
    out = tmp_path / "w.csv"
    rc = main(["trajectory", "--waypoints", "0,0,0;0.3,0.1,0;0.5,0,0.2", "--times", "0,2,4",
               "--v0", "0.1,0,0", "--out", str(out)])
    assert rc == 0
    tr = read_csv(out)
    assert tr.columns() == HEADER.split(",")
    assert tr.n_samples == 2001
    np.testing.assert_allclose(tr.velocity[0], [0.1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(tr.position[1000], [0.3, 0.1, 0], atol=1e-12)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["trajectory", "mjt7", "--out", "x.csv"], "unknown trajectory preset"),
        (["trajectory", "--waypoints", "0,0,0;1,1,1", "--times", "0,0", "--out", "x.csv"],
         "strictly increasing"),
        (["trajectory", "--waypoints", "0,0,0;1,a,1", "--times", "0,1", "--out", "x.csv"],
         "comma-separated numbers"),
        (["trajectory", "--waypoints", "0,0,0;1,1,1", "--out", "x.csv"], "--times"),
        (["trajectory", "mjt1", "--rate", "-5", "--out", "x.csv"], "--rate"),
        (["trajectory", "mjt1", "--mass", "nan", "--out", "x.csv"], "--mass"),
        (["plot", "does-not-exist.csv", "--out", "x.png"], "no such file"),
        (["dataset", "--n", "0", "--out", "x.npz"], "n:"),
        (["trajectory", "mjt1", "--rate", "0.1", "--out", "x.csv"], "fewer than 2 samples"),
        (["trajectory", "--waypoints", "0,0,0;1,1,1", "--times", "0,1.0003", "--out", "x.csv"],
         "whole number of samples"),
        (["inspect", "x.csv", "--rate", "0"], "--rate"),
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err


def test_dataset_and_plot_commands(tmp_path):
    out = tmp_path / "d.npz"
    assert main(["dataset", "--n", "20", "--seed", "3", "--out", str(out)]) == 0
    ds = load_dataset(out)
    assert len(ds) == 20 and ds.params["seed"] == 3 and ds.params["mass_kg"] == 5.0
    csv = tmp_path / "t.csv"
    ds.trajectory(0).to_csv(csv)
    png = tmp_path / "t.png"
    assert main(["plot", str(csv), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_console_entry_point_runs():
    res = subprocess.run([sys.executable, "-m", "cocarry", "--help"], capture_output=True,
                         text=True, check=False)
    assert res.returncode == 0 and "trajectory" in res.stdout


_LEFT_BEHIND = """
import sys
from cocarry.robot import rtde_calls
class Interface:            # stands for an abandoned ur_rtde object (what exit_process checks)
    pass
Interface.__module__ = "rtde_control"
rtde_calls._ABANDONED.append(Interface())
from cocarry.cli import console_main, main
sys.argv = ["cocarry", "trajectory", "mjt1", "--out", sys.argv[1]]
if sys.argv[-1:] and "{which}" == "main":
    print("returned", main(sys.argv[1:]), flush=True)
else:
    console_main()
print("alive", flush=True)
"""


@pytest.mark.parametrize("which", ["main", "console_main"])
def test_only_the_executable_ends_the_process_when_ur_rtde_objects_were_left(tmp_path, which):
    # console_main ends the process with os._exit (ur_rtde's threads would abort its shutdown);
    # main, which tests and scripts call in-process, must return: an os._exit there ended a
    # whole pytest session early, with exit status 0
    code = _LEFT_BEHIND.replace("{which}", which)
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path / "m.csv")],
                       capture_output=True, text=True, timeout=120)
    if which == "main":
        assert p.returncode == 0 and "returned 0" in p.stdout and "alive" in p.stdout, p.stderr
    else:
        assert p.returncode == 0 and "alive" not in p.stdout, p.stderr
    assert (tmp_path / "m.csv").exists()
