"""Measure how `cocarry run --robot` reacts to each fault of the UR emulator (docs/real_robot.md).

    PYTHONPATH=src python scripts/rtde_fault_matrix.py            # all cases, prints a table
    PYTHONPATH=src python scripts/rtde_fault_matrix.py --json out.json protective_stop drop

Each case starts `cocarry emulate-ur` (scene plant, push-and-stop) on a free loopback address,
runs `cocarry run --robot ADDR --scenario push-and-stop --yes --duration 4`, injects the fault
1 s after the first servoL (or answers silently / with garbage from the start, or sends the
client SIGINT at a moment of its life), and reports the exit status, the time from the fault to
the client's exit, the client's last line, and what the robot side saw after the fault
(servoStop, stopScript, watchdog).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time

from cocarry.robot.emulator.process import EmulatorProcess

CASES = {
    "none": {"fault": None},
    "protective_stop": {"fault": "protective_stop@1"},
    "estop": {"fault": "estop@1"},
    "script_stop": {"fault": "script_stop@1"},
    "drop": {"fault": "drop@1"},
    "silence": {"fault": "silence@1"},
    "stale": {"fault": "stale@1"},
    "garbage": {"fault": "garbage=64@1"},
    "latency_20ms": {"fault": "latency=20@1"},
    "jitter_5ms": {"fault": "jitter=5@1"},
    "bias_5N": {"fault": "bias=5,0,0@1", "duration": 6},
    "silent_server": {"answer": "silent"},
    "garbage_server": {"answer": "garbage"},
    "ctrl_c_start": {"sigint": "control script uploaded"},
    "ctrl_c_warmup": {"sigint": "zeroFtSensor"},
    "ctrl_c_loop": {"sigint": "first servoL", "delay": 1.0},
    "ctrl_c_shutdown": {"sigint": "servoStop"},
}
ROBOT_STOP_EVENTS = ("servoStop", "stopScript", "watchdog expired", "program stopped")


def run_case(name: str, spec: dict, duration: float) -> dict:
    opts = {}
    if spec.get("fault"):
        opts["fault"] = [spec["fault"]]
    if spec.get("answer"):
        opts["answer"] = spec["answer"]
    with EmulatorProcess(**opts) as emu:
        env = dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(__file__), "..", "src"))
        argv = [sys.executable, "-m", "cocarry", "run", "--robot", emu.host, "--scenario",
                "push-and-stop", "--yes", "--duration", str(spec.get("duration", duration)),
                "--quiet"]
        t_launch = time.time()
        client = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, env=env)
        t_sigint = None
        if spec.get("sigint"):
            def _interrupt():
                nonlocal t_sigint
                try:
                    emu.wait_for(spec["sigint"], 30)
                except RuntimeError:
                    return
                time.sleep(spec.get("delay", 0.0))
                t_sigint = time.time()
                client.send_signal(signal.SIGINT)

            threading.Thread(target=_interrupt, daemon=True).start()
        try:
            out, err = client.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            client.kill()
            out, err = client.communicate()
        t_exit = time.time()
        time.sleep(0.3)
        st = emu.stats()
    events = st["events"]
    t_fault = next((e["wall"] for e in events if e["event"].startswith("fault ")), None)
    t_fault = t_sigint if t_sigint is not None else t_fault
    t0 = t_fault if t_fault is not None else t_launch
    after = [f"{e['event']} +{(e['wall'] - t0) * 1e3:.0f} ms" for e in events
             if e["wall"] >= t0 - 1e-3 and e["event"].startswith(ROBOT_STOP_EVENTS)]
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("cocarry")]
    tcp0 = next((e.get("tcp") for e in events if e["event"].startswith("fault ")), None)
    return {
        "case": name, "exit": client.returncode,
        "reaction_s": round(t_exit - t0, 3),
        "reference": "SIGINT" if t_sigint else "fault" if t_fault else "launch",
        "last_line": lines[-1] if lines else (out.strip().splitlines() or [""])[-1],
        "robot_side": after[:4],
        "servol_received": st["servol_received"], "servol_executed": st["servol_executed"],
        "tcp_at_fault": tcp0, "tcp_end": st["tcp_position"],
        "traceback": "Traceback" in err,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help=f"cases (default all): {', '.join(CASES)}")
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    names = args.cases or list(CASES)
    results = []
    for n in names:
        r = run_case(n, CASES[n], args.duration)
        results.append(r)
        print(f"{r['case']:<16} exit {r['exit']:>4}  {r['reaction_s']:6.2f} s after "
              f"{r['reference']:<6} | {r['last_line'][:90]} | robot: {', '.join(r['robot_side'])}"
              f" | servoL {r['servol_executed']}/{r['servol_received']}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
