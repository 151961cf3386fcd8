"""`cocarry run --robot` / `cocarry record --robot` against the emulated UR10e (scene plant).

The real ur_rtde 1.6.5 client, in a child `cocarry` process, talks over the real protocols to
one `cocarry emulate-ur` child (the push-and-stop scene: simulated human and object) shared by
the module and reset between tests. Times are measured from the emulator's own record of when
it injected a fault to the client's exit; the bounds are the issue's requirements (the client
reacts in a few ms; the margin is for a loaded machine).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_control", reason="ur-rtde not installed")

from cocarry.robot.emulator.process import EmulatorProcess  # noqa: E402
from cocarry.trajectories import read_csv  # noqa: E402

SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="module")
def emu():
    with EmulatorProcess(scenario="push-and-stop") as e:
        yield e


@pytest.fixture
def fresh(emu):
    emu.reset()
    return emu


def cocarry(*args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "cocarry", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


# the two timing rules relaxed: on a shared 2-core test machine a cycle can take tens of ms
# (the rule then stops the run, as it should on a robot, but these tests are about the rest);
# servo, watchdog (10 Hz) and every other setting are the defaults
RELAXED_TIMING = ("--max-cycle-time", "0.5", "--max-overruns", "1000")


def run_robot(host, *extra, duration=3.0):
    return cocarry("run", "--robot", host, "--scenario", "push-and-stop", "--yes", "--quiet",
                   "--duration", str(duration), *RELAXED_TIMING, *extra)


def finish(proc, timeout=60):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err, time.time()


def events(st, prefix):
    return [e for e in st["events"] if e["event"].startswith(prefix)]


def test_run_with_default_settings_executes_the_servol_targets(fresh, tmp_path):
    rc, out, err, _ = finish(run_robot(fresh.host, "--out", str(tmp_path / "run")))
    assert rc == 0, err
    assert "run: done, robot stopped" in out
    time.sleep(0.2)
    st = fresh.stats()
    assert st["servol_received"] >= 1490            # 1500 cycles, one servoL each
    # >= 90 % measured on an idle machine (docs/real_robot.md); the kick-after-servoL bug gave 4 %,
    # and a loaded shared test machine delays this process by milliseconds at times
    assert st["servol_executed"] >= 0.6 * st["servol_received"]
    assert st["watchdog_fired"] == 0
    names = [e["event"] for e in st["events"]]
    assert names.index("servoStop") < names.index("stopScript")
    # the robot's log reads back (its cycle time is strictly increasing even when a cycle read a
    # package the robot had not yet renewed: that one's robot_t repeats)
    traj = read_csv(tmp_path / "run" / "signals.csv")
    assert traj.n_samples == 1500
    assert "robot_t" in traj.extras


@pytest.mark.parametrize("fault, words", [("protective_stop", "protective stop"),
                                          ("drop", "lost connection")])
def test_protective_stop_and_dropped_connection_exit_3_within_1_s(fresh, fault, words):
    fresh.fault(f"{fault}@servo+1")
    rc, out, err, t_exit = finish(run_robot(fresh.host, duration=5.0))
    assert rc == 3, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("cocarry run: robot stopped:") and words in last
    st = fresh.stats()
    t_fault = events(st, "fault ")[0]["wall"]
    assert t_exit - t_fault < 1.0
    assert "Traceback" not in err


def test_an_offset_step_with_the_human_still_stops_the_run(fresh, tmp_path):
    # push-and-stop: the human pushes 0.3 m in 1.5 s and holds still; 4 s after the first servoL
    # the sensor's offset steps by 5 N
    fresh.fault("bias=5,0,0@servo+4")
    rc, out, err, t_exit = finish(run_robot(fresh.host, "--out", str(tmp_path / "run"),
                                            duration=7.0))
    assert rc == 3, err
    last = err.strip().splitlines()[-1]
    assert "F/T offset changed" in last and "re-zero" in last, last
    st = fresh.stats()
    fault = events(st, "fault bias")[0]
    assert t_exit - fault["wall"] < 1.0
    moved = np.linalg.norm(np.array(st["tcp_position"]) - np.array(fault["tcp"]))
    assert moved < 0.05


def test_silent_robot_exit_within_3_s(fresh, tmp_path):
    fresh.fault("silence@servo+1")
    rc, out, err, t_exit = finish(run_robot(fresh.host, "--out", str(tmp_path / "run"),
                                            duration=5.0))
    assert rc == 3, err
    assert "stale data" in err.strip().splitlines()[-1]
    t_fault = events(fresh.stats(), "fault ")[0]["wall"]
    assert t_exit - t_fault < 3.0
    # the stop is raised inside the read of a cycle that logged nothing: the log ends at the
    # last cycle that did (an empty row of NaN made signals.csv unreadable)
    traj = read_csv(tmp_path / "run" / "signals.csv")
    assert 100 <= traj.n_samples < 2500          # 1 s of 500 Hz cycles, fewer on a loaded machine


@pytest.mark.parametrize("mode, words", [
    ("silent", "did not answer"),
    pytest.param("garbage", "not the UR protocol", marks=pytest.mark.slow)])
def test_a_server_that_is_not_a_ur_fails_the_start_with_one_line(fresh, mode, words):
    fresh.answer(mode)
    t0 = time.time()
    try:
        rc, out, err, t_exit = finish(run_robot(fresh.host))
    finally:
        fresh.answer("normal")
    assert rc == 2
    assert t_exit - t0 < 15.0
    assert "Traceback" not in err
    errors = [ln for ln in err.splitlines() if ln.startswith("cocarry run: error:")]
    assert len(errors) == 1 and words in errors[0]
    assert fresh.stats()["script_uploads"] == 0


@pytest.mark.parametrize("moment, delay", [
    ("control script uploaded", 0.0),                                    # start
    pytest.param("zeroFtSensor", 0.0, marks=pytest.mark.slow),           # warm-up
    ("first servoL", 0.5),                                               # loop
    pytest.param("servoStop", 0.0, marks=pytest.mark.slow)])             # shutdown
def test_ctrl_c_at_any_moment_exits_130_and_stops_the_robot(fresh, moment, delay):
    proc = run_robot(fresh.host, duration=2.0)
    sent = {}

    def interrupt():
        fresh.wait_for(moment, 30)
        time.sleep(delay)
        sent["t"] = time.time()
        proc.send_signal(signal.SIGINT)

    th = threading.Thread(target=interrupt, daemon=True)
    th.start()
    rc, out, err, _ = finish(proc)
    th.join(5)
    assert "t" in sent, "the moment never came"
    assert rc == 130, err
    assert "interrupted" in err and "Traceback" not in err
    time.sleep(0.3)
    st = fresh.stats()
    assert st["runtime_state"] == "STOPPED"
    stops = [e for e in st["events"] if e["wall"] >= sent["t"] - 0.05
             and e["event"] in ("stopScript", "watchdog expired")]
    assert stops, st["events"]


def test_record_killed_leaves_the_samples_on_disk(fresh, tmp_path):
    out = tmp_path / "rec.csv"
    proc = cocarry("record", "--robot", fresh.host, "--out", str(out), "--duration", "20",
                   *RELAXED_TIMING)
    t_rec = None
    for line in proc.stdout:
        if "recording" in line:
            t_rec = time.monotonic()
            break
    assert t_rec is not None, proc.stderr.read()
    time.sleep(3.5 - (time.monotonic() - t_rec))
    proc.kill()
    rest, err = proc.communicate(timeout=20)
    partial = tmp_path / "rec.partial.csv"
    assert partial.exists(), (rest, err, fresh.log[-10:])
    traj = read_csv(partial)
    assert traj.duration >= 3.0
    assert traj.n_samples >= 1400


def test_record_to_an_unwritable_place_fails_before_touching_the_robot(fresh):
    rc, out, err, _ = finish(cocarry("record", "--robot", fresh.host, "--out", "/proc/x.csv",
                                     "--duration", "5"))
    assert rc == 4
    assert "cannot write the recording to /proc/x.partial.csv" in err
    assert fresh.stats()["rtde_connections"] == 0


def test_a_start_the_robot_refuses_exits_2_with_one_line_not_sigabrt(fresh):
    # a protective stop before the start: ur_rtde's control interface cannot start its script;
    # the receive interface it leaves behind used to abort the interpreter's shutdown (-6)
    fresh.fault("protective_stop")
    rc, out, err, _ = finish(run_robot(fresh.host, duration=1.0))
    assert rc == 2, err
    assert err.strip().splitlines()[-1].startswith("cocarry run: error: could not start")
    assert "terminate called" not in err and "Traceback" not in err
