"""``cocarry emulate-ur``: an emulated UR10e controller for trying the real-robot path."""

from __future__ import annotations

import os
import signal
import sys
import threading

os.environ.setdefault("MUJOCO_GL", "egl")

NAME = "emulate-ur"
HELP = "emulate a UR10e controller (RTDE, dashboard, script port) driven by the simulation"
DESCRIPTION = """\
Emulate a UR10e controller on this computer, so that `cocarry run --robot HOST` and
`cocarry record --robot HOST` (and any ur_rtde program) can be tried before the real robot.

It speaks the real protocols: RTDE v2 on port 30004, the dashboard server on 29999 and URScript
on 30003/30002/30001. The ur_rtde control script uploaded by the client is recognised (not
interpreted: its command-register protocol is re-implemented). The arm is the simulated UR10e
of a scenario's co-carrying scene, with the simulated human and the carried object (--scenario,
default push-and-stop): servoL goes through an approximation of the UR's servoj lookahead/gain
filter, then the simulation's IK and joint PD; getActualTCPForce is the simulated wrench with the
configured payload removed (the scenario's object) and zeroed by zeroFtSensor, base-frame axes.
The scenario restarts each time a control script is uploaded. --plant kinematic: a TCP that is
exactly the command and a constant wrench (no physics; fast).

ur_rtde's ports are fixed, so run parallel emulators on distinct loopback addresses:
  cocarry emulate-ur --host 127.0.0.2 &   then   cocarry run --robot 127.0.0.2 ...
(ur_rtde skips its remote-control check only for 127.0.0.1 and localhost.)

Faults (--fault, repeatable, or typed on stdin as `fault SPEC`): NAME[=VALUE][@[CLOCK+]T], T in
seconds after CLOCK = servo (first servoL; default), script (upload) or start:
  protective_stop, estop, script_stop (from the pendant), silence, stale (timestamps),
  drop (close every connection), latency=MS, jitter=MS, garbage=BYTES,
  bias=FX,FY,FZ (F/T offset step, N, base frame), clear.
  e.g. --fault protective_stop@1.5   --fault bias=5,0,0@servo+1
Other stdin commands: answer normal|silent|garbage, reset (clear faults and safety stops),
stats (prints STATS {json}), quit.

Stats (--stats FILE, written on exit and every second): servoL packages received and executed
by the emulated script, packages per input recipe, commands executed, script uploads, watchdog
expiries, and timed events (faults, first servoL, servoStop, stopScript, ...).
"""


def add_arguments(parser):
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; any 127.x.y.z works)")
    parser.add_argument("--plant", choices=("scene", "kinematic"), default="scene",
                        help="the arm: the scenario's simulated scene (default) or kinematic")
    parser.add_argument("--scenario", default="push-and-stop",
                        help="scenario TOML file or shipped scenario name for the scene plant "
                        "(default push-and-stop)")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a fault (repeatable; see above)")
    parser.add_argument("--answer", choices=("normal", "silent", "garbage"), default="normal",
                        help="silent: accept connections but never answer; garbage: answer "
                        "RTDE with random bytes (emulate a device that is not a UR)")
    parser.add_argument("--version-string", default="5.15.0.0", metavar="X.Y.Z.B",
                        help="PolyScope version reported (default 5.15.0.0)")
    parser.add_argument("--no-remote-control", action="store_true",
                        help="report remote control off (the client must refuse to start)")
    parser.add_argument("--stats", metavar="FILE", help="write the stats JSON here")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="exit after S seconds (default: until quit, Ctrl-C or SIGTERM)")


def _version(text: str) -> tuple[int, int, int, int]:
    from ...errors import CocarryError

    parts = text.split(".")
    if len(parts) != 4 or not all(p.isdigit() for p in parts):
        raise CocarryError(f"--version-string: expected X.Y.Z.B, got {text!r}")
    return tuple(int(p) for p in parts)


def _plant(args):
    from ...robot.emulator import KinematicPlant

    if args.plant == "kinematic":
        return KinematicPlant()
    from ...system.cli_support import resolve_scenario
    from ...system.emulated_plant import ScenePlant

    return ScenePlant(resolve_scenario(args.scenario))


def run(args) -> int:
    from ...errors import CocarryError
    from ...robot.emulator import EmulatorServer, UrController, parse_fault
    from ...robot.rtde_backend import validate_host

    host = validate_host(args.host)
    # hand the GIL over every 0.5 ms (default 5 ms): the connection threads must apply a client's
    # package within its 2 ms cycle, between the real-time loop's cycles
    sys.setswitchinterval(5e-4)
    version = _version(args.version_string)
    faults = [parse_fault(f) for f in args.fault]
    if args.duration is not None and not args.duration > 0:
        raise CocarryError(f"--duration: must be > 0, got {args.duration}")
    plant = _plant(args)
    ctrl = UrController(plant, version=version, remote_control=not args.no_remote_control)
    for f in faults:
        ctrl.schedule(f)
    server = EmulatorServer(ctrl, host, answer=args.answer, out=sys.stdout)
    try:
        server.start()
    except OSError as exc:
        plant.close()
        raise CocarryError(f"{exc.strerror} (another emulator or robot driver on this address?"
                           " use another --host, e.g. 127.0.0.2)") from None
    what = f"scenario {args.scenario}" if args.plant == "scene" else "kinematic plant"
    server.say(f"listening on {host} (RTDE 30004, dashboard 29999, script 30003/30002/30001); "
               f"UR10e, PolyScope {args.version_string}, {what}; stdin: fault SPEC | reset | "
               "stats | quit")
    for f in faults:
        server.say(f"fault {f} scheduled")

    def _stdin():
        for line in sys.stdin:
            reply = server.command(line)
            if reply:
                print(reply if reply.startswith("STATS ") else f"emulate-ur: {reply}",
                      flush=True)

    if sys.stdin is not None and not sys.stdin.closed:
        threading.Thread(target=_stdin, daemon=True, name="stdin").start()

    def _term(signum, frame):
        server.close()

    old = signal.signal(signal.SIGTERM, _term)
    try:
        waited = 0.0
        while not server.wait(1.0):
            waited += 1.0
            if args.stats:
                server.write_stats(args.stats)
            if args.duration is not None and waited >= args.duration:
                break
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)
        server.close()
        if args.stats:
            server.write_stats(args.stats)
    st = ctrl.stats_dict()
    server.say(f"stopped: {st['servol_received']} servoL packages received, "
               f"{st['servol_executed']} executed; {st['script_uploads']} script uploads, "
               f"{st['watchdog_fired']} watchdog expiries")
    return 0
