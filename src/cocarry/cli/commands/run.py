"""``cocarry run``: the co-carrying pipeline on the real UR10e (or a dry run in simulation)."""

from __future__ import annotations

import contextlib
import os
import sys
import time

from ...robot.rtde_cli import SAFETY_HELP

os.environ.setdefault("MUJOCO_GL", "egl")

NAME = "run"
HELP = "run a co-carrying scenario's controller on the real UR10e over RTDE (or --dry-run)"
DESCRIPTION = f"""\
Run the pipeline of a scenario (thesis Fig. 5.1: payload compensation, filter, intention
predictor, impedance estimator, admittance + energy tank + limits) at 500 Hz on a real UR10e
with servoL, or with --dry-run on the simulated UR10e through exactly the same loop, timing and
safety code. On the real robot the scenario's [human] and [trajectory] tables are ignored (the
human is real) and the robot starts from wherever it is (jog it there with the pendant first);
the run lasts --duration seconds (default: the scenario's duration). --set table.key=value
(repeatable) changes a scenario key for this run (e.g. --set admittance.damping=20); the run
folder's run.json records them as "overrides".

Payload: the F/T sensor is zeroed at start WITH the object attached, so the object's weight is
already removed; the scenario's payload compensation is therefore switched off on the real robot
unless --keep-payload-compensation (use that only if the object was attached after zeroing).

--dry-run paces the loop in real time (PeriodTimer, 2 ms) with all safety rules active, so it
also tells whether this computer holds the period; --no-realtime runs as fast as possible with
the two timing rules off (for comparing with `cocarry simulate`).

Before moving the real robot the command asks for confirmation (type 'yes'), unless --yes.
--out DIR writes signals.csv/.npz (incl. the clamped pose actually sent), metrics.json and
scenario.json (dry runs: the same run folder and figures as `cocarry simulate`).
--rerun [FILE.rrd] writes a Rerun recording of the scene and every signal (default
recording.rrd in --out), --rerun-spawn streams it to a viewer: both from the recorded arrays
after the loop has ended, so they add nothing to the 500 Hz cycle.

--out DIR is checked writable before anything starts; a reused folder's previous run files are
removed first, and its run.json (written last) says complete, interrupted (Ctrl-C, SIGTERM) or
failed (a safety stop, with the reason).

Exit status: 0 done, 2 bad arguments or robot not reachable, 3 robot stopped by a safety rule,
4 the run folder could not be written, 130 interrupted (docs/cli.md).

{SAFETY_HELP}"""

EXIT_SAFETY_STOP = 3


def add_arguments(parser):
    from ...robot.rtde_cli import add_robot_arguments

    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--robot", metavar="IP", help="the real robot's IP address")
    mode.add_argument("--dry-run", action="store_true",
                      help="run the same loop against the simulation backend")
    parser.add_argument("--scenario", required=True,
                        help="scenario TOML file (or the name of a shipped scenario)")
    from ...system.cli_support import add_set_argument

    add_set_argument(parser)
    parser.add_argument("--out", metavar="DIR", help="write the run folder here")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="run S seconds (default: the scenario's duration)")
    parser.add_argument("--no-realtime", action="store_true",
                        help="dry run only: as fast as possible, timing rules off")
    parser.add_argument("--keep-payload-compensation", action="store_true",
                        help="real robot only: keep the scenario's payload compensation")
    parser.add_argument("--yes", action="store_true",
                        help="real robot only: do not ask for confirmation before moving")
    parser.add_argument("--no-plots", action="store_true", help="dry run: skip the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    from ...system.rerun_log import add_rerun_arguments

    add_rerun_arguments(parser)
    add_robot_arguments(parser)


def _n_cycles(args, scen) -> int:
    from ...errors import CocarryError

    duration = scen.duration if args.duration is None else args.duration
    if not (0 < duration <= 3600):
        raise CocarryError(f"--duration: must be in (0, 3600] s, got {duration}")
    return max(1, int(round(duration / scen.dt)))


def _loop_metrics(res, limits, mode: str) -> dict:
    import numpy as np

    m = {"mode": mode, "n_cycles": res.n_cycles, "stopped_by_safety": bool(res.stop_reason),
         "stop_reason": res.stop_reason, "interrupted": res.interrupted,
         "n_commands_clamped": res.n_clamped, "timing": res.stats,
         "safety_limits": {k: getattr(limits, k) for k in limits.__dataclass_fields__}}
    w = res.log["wrench_raw"]
    ok = np.isfinite(w).all(axis=1)
    if ok.any():
        m["peak_raw_force"] = float(np.linalg.norm(w[ok, :3], axis=1).max())
    return m


def run(args) -> int:
    from ...errors import CocarryError
    from ...robot import rtde_cli
    from ...system.cli_support import apply_set, record_overrides, resolve_scenario

    if args.robot is not None and args.no_realtime:
        raise CocarryError("--no-realtime: only for --dry-run (the robot sets the pace)")
    if args.dry_run and (args.keep_payload_compensation or args.yes):
        raise CocarryError("--keep-payload-compensation/--yes: only with --robot")
    from ...system.rerun_log import target_from_args

    # checked before the loop: a missing Rerun SDK or a bad file name must not cost a run
    args.rerun_target = target_from_args(
        args, default=None if args.out is None else f"{args.out}/recording.rrd")
    scen = apply_set(resolve_scenario(args.scenario), args)
    n = _n_cycles(args, scen)
    limits = rtde_cli.limits_from_args(args)
    servo = rtde_cli.servo_from_args(args)
    from ...robot.rtde_calls import exit_process
    from ...system.runner import run_folder

    # the run folder is made (and so checked writable) before the robot is touched
    with (run_folder(args.out) if args.out else contextlib.nullcontext()) as folder:
        record_overrides(folder, args)
        if args.dry_run:
            return _dry_run(args, scen, n, limits, folder)
        status, abandoned = _robot_run(args, scen, n, limits, servo, folder)
    return exit_process(status, abandoned)


def _outcome(folder, res) -> None:
    """The run folder's final status from the loop's result."""
    if folder is None:
        return
    if res.interrupted:
        folder.outcome = ("interrupted", "interrupted, robot stopped")
    elif res.stop_reason:
        folder.outcome = ("failed", f"robot stopped: {res.stop_reason}")


def _progress(args, desc):
    from ...system.cli_support import progress_bar

    return progress_bar(desc, not args.quiet)


def object_wrist_torque(scen) -> float:
    """Static torque [N·m] the scenario's object puts on the wrist sensor when held
    horizontally by one end: ``mass · g · length / 2`` (0 for a massless object)."""
    from ... import GRAVITY

    obj = scen["object"]
    if obj["kind"] == "massless":
        return 0.0
    return float(obj["mass"]) * GRAVITY * float(obj["length"]) / 2.0


def _robot_run(args, scen, n, limits, servo, folder) -> tuple[int, tuple]:
    """Exit status and the connection's abandoned objects (for ``exit_process``)."""
    from ...errors import CocarryError
    from ...outputs import save_csv, save_npz
    from ...robot import rtde_cli
    from ...robot.rtde_loop import run_pipeline
    from ...system import Pipeline
    from ...system.runner import SIGNALS_FMT
    from .._common import write_json

    if scen["predictor"]["name"] == "oracle":
        raise CocarryError("predictor 'oracle' is the simulated human's true intention (ground "
                           "truth): it does not exist on the real robot; use --dry-run")
    if not args.keep_payload_compensation and scen["object"]["compensate"]:
        scen = scen.replace(object={"compensate": False})
        print("run: payload compensation off (the sensor is zeroed with the object attached)")
    tq = object_wrist_torque(scen)
    if tq > 0.7 * limits.torque_limit:
        print(f"run: warning: the scenario's object ({scen['object']['mass']:g} kg, "
              f"{scen['object']['length']:g} m) loads the wrist with about {tq:.1f} N·m at rest "
              f"(mass · g · half its length), {'beyond' if tq >= limits.torque_limit else 'near'}"
              f" the sensor's ±{limits.torque_limit:g} N·m: readings may saturate (the run then "
              "stops, [big_torque]); carry a lighter or shorter object", file=sys.stderr)
    pipeline = Pipeline(scen)
    if not args.yes:
        if not sys.stdin.isatty():
            raise CocarryError("--yes: needed to move the real robot without a terminal")
        print(f"run: the robot at {args.robot} will move under admittance control for "
              f"{n * scen.dt:.1f} s (limits: {limits.max_speed:g} m/s, step "
              f"{limits.max_step:g} m). Keep the emergency stop at hand.")
        if input("run: type 'yes' to start: ").strip().lower() != "yes":
            print("run: not started")
            if folder is not None:
                folder.outcome = ("failed", "not started (not confirmed)")
            return 0, ()
    # compile (or load) the loop's kernels before connecting: a cold numba cache takes seconds,
    # and nothing may hold up the cycles between setWatchdog and the loop
    from ...system.runner import warm_up_kernels

    warm_up_kernels()
    robot = rtde_cli.make_rtde_backend(args.robot, limits, servo,
                                       connect_timeout=args.connect_timeout,
                                       watchdog_hz=args.watchdog_hz)
    print(f"run: connecting to {args.robot}; the F/T sensor will be zeroed: hold the object "
          "still, do not push")
    cb, close = _progress(args, f"run {scen.name} on {args.robot}")
    try:
        with rtde_cli.sigterm_as_interrupt():
            res = run_pipeline(robot, pipeline, n, progress=cb)
    finally:
        close()
    metrics = _loop_metrics(res, limits, "robot")
    metrics.update(robot=args.robot, scenario=scen.name,
                   servo={"lookahead_time": servo.lookahead_time, "gain": servo.gain})
    abandoned = getattr(getattr(robot, "connection", None), "abandoned", ())
    if folder is not None:
        header, data = res.columns()
        save_csv(folder.file("signals.csv"), data, header, fmt=SIGNALS_FMT)
        save_npz(folder.file("signals.npz"), **res.log)
        write_json(folder.file("scenario.json"), scen.to_dict())
        write_json(folder.file("metrics.json"), metrics)
        _outcome(folder, res)
        print(f"run: wrote {folder}")
    if res.n_cycles >= 1:
        from ...system.rerun_log import record_run

        # after the loop, from the recorded arrays: nothing is logged inside the 500 Hz cycle
        record_run(getattr(args, "rerun_target", None), res.log, scen, name=scen.name,
                   folder=folder)
    return _report(res), abandoned


def _report(res) -> int:
    s = res.stats
    if s.get("n_cycles"):
        print(f"run: {res.n_cycles} cycles, {s['n_overruns']} overruns, period error p99 "
              f"{s['period_error_p99_s'] * 1e3:.3f} ms, {res.n_clamped} commands clamped")
    if res.interrupted:
        print("cocarry run: interrupted, robot stopped", file=sys.stderr)
        return 130
    if res.stop_reason:
        print(f"cocarry run: robot stopped: {res.stop_reason}", file=sys.stderr)
        return EXIT_SAFETY_STOP
    print("run: done, robot stopped")
    return 0


def _dry_run(args, scen, n, limits, folder) -> int:
    """The real-robot loop (:func:`cocarry.robot.rtde_loop.run_pipeline`) with the simulation
    backend and the simulated human of ``cocarry simulate``, logged like it."""
    import dataclasses

    import numpy as np

    from ...robot import rtde_cli
    from ...robot.rtde_backend import SafeBackend
    from ...robot.rtde_loop import run_pipeline
    from ...robot.rtde_timing import PeriodTimer
    from ...system import (
        WORLD_KEYS,
        CycleRecorder,
        RunResult,
        attach_human,
        build_run,
        compute_metrics,
        write_run,
    )
    from ...system.cli_support import summary_lines

    # the simulated robot's and human's compiled functions are loaded from numba's cache on
    # their first call (10-15 ms each: the first timed cycle took 27 ms, over the 20 ms rule):
    # one cycle of a spare copy of the scene first
    spare_model, spare, _, _ = build_run(scen)
    attach_human(scen, spare_model, spare, n)
    st0 = spare.start()
    spare.command_pose(st0.tcp_position, st0.tcp_quat)
    spare.wait_period()
    spare.read()
    model, backend, pipeline, _ = build_run(scen)
    if args.no_realtime:
        limits = dataclasses.replace(limits, max_cycle_time=1e9, max_consecutive_overruns=10**9)
    pacer = None if args.no_realtime else PeriodTimer(scen.dt)
    # the simulated sensor reads the payload's weight; the UR reports the wrench with the configured
    # payload removed, so the sensor-range rule checks the payload-compensated wrench here
    from ...system import PayloadCompensation

    payload = PayloadCompensation(backend.payload_mass, backend.payload_com)

    def checked_wrench(s):
        # before the first physics step (t = 0) the simulated F/T sensor has not felt the
        # payload yet (it reads about half its weight), so there is nothing to check yet
        if s.t <= 0.0:
            return np.zeros(6)
        return payload(s.wrench, s.tcp_quat)

    robot = SafeBackend(backend, limits, pacer=pacer, checked_wrench=checked_wrench)
    # the simulated human and the world-side log of `cocarry simulate` (one shared set-up, so
    # the dry run and the simulation cannot drift apart); the loop logs the controller side
    human = attach_human(scen, model, backend, n)
    rec = CycleRecorder(n, keys=WORLD_KEYS)
    ctx = {}

    def on_cycle(k, state, out):
        rec.world(k, pipeline, backend, human)
        ctx["n"] = k + 1

    cb, close = _progress(args, f"dry run {scen.name}")
    wall0 = time.perf_counter()
    try:
        with rtde_cli.sigterm_as_interrupt():
            res = run_pipeline(robot, pipeline, n, on_cycle=on_cycle, progress=cb)
    finally:
        close()
    wall = time.perf_counter() - wall0
    m = ctx.get("n", 0)  # complete cycles (a stop mid-cycle leaves a partial last row)
    if m < 2:
        _outcome(folder, res)
        return _report(res)
    log = {**{k: v[:m] for k, v in res.log.items()}, **rec.rows(m, WORLD_KEYS)}
    metrics = compute_metrics(log, wall_time=wall, fault=res.stop_reason,
                              v_limit=scen["limits"]["max_tcp_speed"], dt=scen.dt)
    metrics["ik_failures"] = int(backend.ik_failures)
    metrics["torque_saturated_steps"] = int(backend.torque_saturated)
    metrics["dry_run"] = _loop_metrics(res, limits, "dry-run" + (
        "" if pacer else " (not real time)"))
    result = RunResult(scenario=scen, log=log, metrics=metrics,
                       info={"n_planned": n, "model_timestep": model.opt.timestep})
    if folder is not None:
        write_run(result, folder, plots=not args.no_plots, log=print)
        _outcome(folder, res)
    from ...system.rerun_log import record_run

    # after the loop, from the recorded arrays: nothing is logged inside the 500 Hz cycle
    record_run(getattr(args, "rerun_target", None), log, scen, name=scen.name, folder=folder)
    for line in summary_lines(result, None if folder is None else folder.path):
        print(line)
    return _report(res)
