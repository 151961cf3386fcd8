"""``cocarry record``: record hand-guided trajectories on a real UR10e (thesis §3.1, done right)."""

from __future__ import annotations

import queue
import sys
import threading
from pathlib import Path

from ...robot.rtde_cli import SAFETY_HELP

NAME = "record"
HELP = "record hand-guided (free drive) trajectories on a real UR10e over RTDE"
DESCRIPTION = f"""\
Record trajectories by hand-guiding a real UR10e in free drive, at 500 Hz, with the controller's
timestamps: TCP pose (base frame), wrench at the TCP in base-frame axes AND in TCP-frame axes,
joint angles and joint speeds. Saved as a project CSV (cocarry.trajectories.Trajectory, extra
columns qd1..qd6, fx_tcp..tz_tcp, rx,ry,rz, t_robot) plus FILE.json with the run's metadata, or
in the thesis recorder's format with --format thesis (pose, TCP-frame force, joints; no time).

Non-interactive: --duration S turns free drive on, records S seconds, saves, stops.
Interactive (no --duration): type a command and Enter:
  f  toggle free drive (the F/T sensor is zeroed just before: hands off the tool when typing f)
  r  start / stop recording      s  save the last recording
  q  quit (stops the robot); end of input also quits.
Each save writes --out; later saves add _2, _3, ... before the suffix. While a recording runs,
its samples are appended to <out>.partial.csv (at least every 0.25 s), so a crash, kill -9 or
power cut loses at most the last quarter second; saving writes --out and removes the partial
file, an unsaved recording stays in it (a project CSV: cocarry plot / read_csv read it). The
output folder is checked writable before connecting to the robot.
--rerun [FILE.rrd] also writes each saved recording as a Rerun recording (default: --out with
the suffix .rrd, numbered like it), --rerun-spawn streams it to a viewer; both when the recording
is saved, from its samples, so nothing is added to the 500 Hz cycle.

{SAFETY_HELP}
  While recording, no motion is commanded: the human moves the robot in free drive.
"""

EXIT_SAFETY_STOP = 3


def add_arguments(parser):
    from ...robot.rtde_cli import add_robot_arguments

    parser.add_argument("--robot", required=True, metavar="IP", help="robot IP address")
    parser.add_argument("--out", required=True, metavar="FILE", help="output CSV file")
    parser.add_argument("--format", choices=("project", "thesis"), default="project",
                        help="project CSV (default) or the thesis recorder's format")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="record S seconds in free drive, save and exit (non-interactive)")
    parser.add_argument("--free-axes", metavar="AXES",
                        help="free-drive axes as 6 comma-separated 0/1 (x,y,z,rx,ry,rz, base "
                        "frame; uses freedriveMode, PolyScope >= 5.10); default: all (teachMode)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    from ...system.rerun_log import add_rerun_arguments

    add_rerun_arguments(parser)
    add_robot_arguments(parser, motion=False)


def _save(rec, path: Path, fmt: str, meta: dict, rerun=None, k: int = 1) -> Path:
    from ...system.rerun_log import RerunTarget, log_from_trajectory, record_run
    from ...trajectories import write_thesis_recording
    from .._common import write_json

    traj = rec.to_trajectory(meta)
    if fmt == "thesis":
        write_thesis_recording(traj, path)
    else:
        traj.to_csv(path)
    write_json(path.with_name(path.name + ".json"), {**traj.meta, "n_samples": traj.n_samples,
                                                     "duration_s": traj.duration,
                                                     "format": fmt})
    print(f"record: saved {traj.n_samples} samples ({traj.duration:.2f} s) to {path}")
    if rerun is not None:
        target = RerunTarget(path=None if rerun.path is None else _numbered(rerun.path, k),
                             spawn=rerun.spawn)
        record_run(target, log_from_trajectory(traj), None, name=path.stem)
    return path


def _numbered(path: Path, k: int) -> Path:
    return path if k == 1 else path.with_name(f"{path.stem}_{k}{path.suffix}")


def _stdin_commands() -> queue.Queue:
    """Lines typed on stdin, read by a daemon thread (the 500 Hz loop polls the queue); ``None``
    marks the end of input."""
    q: queue.Queue = queue.Queue()

    def reader():
        for line in sys.stdin:
            q.put(line.strip().lower())
        q.put(None)

    threading.Thread(target=reader, daemon=True, name="record-stdin").start()
    return q


def run(args) -> int:
    from ...errors import CocarryError
    from ...robot import rtde_cli
    from ...robot.rtde_recorder import Recording
    from ...robot.rtde_safety import SafetyStopError
    from .._common import parse_vector

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise CocarryError(f"--out: expected a .csv file name, got {args.out!r}")
    if out.exists() and not args.overwrite:
        raise CocarryError(f"--out: {out} exists (use --overwrite)")
    if out.parent and not out.parent.exists():
        raise CocarryError(f"--out: folder {out.parent} does not exist")
    if args.duration is not None and not (0 < args.duration <= 3600):
        raise CocarryError(f"--duration: must be in (0, 3600] s, got {args.duration}")
    free_axes = None
    if args.free_axes is not None:
        v = parse_vector(args.free_axes, "--free-axes", 6)
        if not all(x in (0.0, 1.0) for x in v) or not any(v):
            raise CocarryError(f"--free-axes: expected six 0/1 values, not all 0, got "
                               f"{args.free_axes!r}")
        free_axes = [int(x) for x in v]
    limits = rtde_cli.limits_from_args(args)
    from ...system.rerun_log import target_from_args

    rerun = target_from_args(args, default=out.with_suffix(".rrd"))

    def partial_of(path: Path) -> Path:
        return path.with_name(path.stem + ".partial.csv")

    robot = rtde_cli.make_rtde_backend(args.robot, limits, connect_timeout=args.connect_timeout,
                                       watchdog_hz=args.watchdog_hz)
    # the stream file of the first recording: created now (the backend does not connect before
    # start()), so that an unwritable --out fails before the robot is touched
    first = Recording(stream=partial_of(out))
    if args.duration is None:
        first.close(remove=True)
    meta = {"robot": args.robot, "dt_s": robot.dt, "free_axes": free_axes or "all (teachMode)"}

    rec: Recording | None = None
    recording = False
    unsaved = False
    n_saved = 0
    status = 0
    print(f"record: connecting to {args.robot}; the F/T sensor will be zeroed: hands off the tool")
    try:
        with rtde_cli.sigterm_as_interrupt(), robot:
            robot.start()
            print("record: connected, sensor zeroed")
            if args.duration is not None:
                n_cycles = max(2, round(args.duration / robot.dt))
                robot.set_free_drive(True, free_axes, zero_ft=False)  # zeroed by start()
                print(f"record: free drive ON, recording {args.duration:g} s")
                rec, unsaved = first, True
                for _ in range(n_cycles):
                    rec.add(robot.read())
                    robot.wait_period()
                robot.set_free_drive(False)
                rec.close()
                _save(rec, out, args.format, {**meta, **robot.stats.summary()}, rerun)
                rec.close(remove=True)
                unsaved = False
            else:
                cmds = _stdin_commands()
                print("record: commands: f = free drive on/off, r = start/stop recording, "
                      "s = save, q = quit")
                while True:
                    state = robot.read()
                    if recording:
                        rec.add(state)
                    try:
                        cmd = cmds.get_nowait()
                    except queue.Empty:
                        cmd = ""
                    if cmd is None or cmd == "q":
                        break
                    if cmd == "f":
                        on = not robot.connection.free_drive_active
                        robot.set_free_drive(on, free_axes)
                        print(f"record: free drive {'ON' if on else 'OFF'}")
                    elif cmd == "r":
                        recording = not recording
                        if recording:
                            rec = Recording(stream=partial_of(_numbered(out, n_saved + 1)))
                            unsaved = True
                            print(f"record: recording ... (streaming to {rec.stream})")
                        else:
                            rec.close()
                            print(f"record: stopped, {len(rec)} samples")
                    elif cmd == "s":
                        if rec is None or recording:
                            print("record: nothing to save (stop the recording first with r)")
                        else:
                            n_saved += 1
                            _save(rec, _numbered(out, n_saved), args.format,
                                  {**meta, **robot.stats.summary()}, rerun, n_saved)
                            rec.close(remove=True)
                            unsaved = False
                    elif cmd:
                        print(f"record: unknown command {cmd!r} (f, r, s, q)")
                    robot.wait_period()
    except SafetyStopError as exc:
        print(f"cocarry record: {exc}", file=sys.stderr)
        status = EXIT_SAFETY_STOP
    except KeyboardInterrupt:
        print("cocarry record: interrupted, robot stopped", file=sys.stderr)
        status = 130
    finally:
        if unsaved and rec is not None:
            rec.close()
            if len(rec) >= 2:
                print(f"record: the unsaved recording ({len(rec)} samples) is in {rec.stream}")
            else:
                rec.stream.unlink(missing_ok=True)
        elif rec is None or rec is not first:
            first.close(remove=True)
    s = robot.stats.summary()
    if s["n_cycles"]:
        print(f"record: {s['n_cycles']} cycles, {s['n_overruns']} overruns, period error p99 "
              f"{s['period_error_p99_s'] * 1e3:.3f} ms; robot stopped ({robot.stop_reason})")
    from ...robot.rtde_calls import exit_process

    return exit_process(status, getattr(getattr(robot, "connection", None), "abandoned", ()))
