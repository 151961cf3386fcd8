"""``cocarry human``: simulate a human carrying the object with an admittance robot.

Writes the recorded data as a project CSV (``t,x,y,z,vx..,ax..,fx,fy,fz`` plus the true force,
the intention and the probe as extra columns) and a JSON of the human's true parameters.
"""

from __future__ import annotations

NAME = "human"
HELP = "simulate a human arm (ground truth) and write its data + true parameters"


def add_arguments(parser):
    parser.add_argument("--out", default="runs/human", help="output folder (default runs/human)")
    parser.add_argument("--mass", default="1.0", help="M_h [kg]: one value or x,y,z")
    parser.add_argument("--damping", default="20", help="D_h [N·s/m]: one value or x,y,z")
    parser.add_argument("--stiffness", default="500", help="K_h [N/m]: one value or x,y,z")
    parser.add_argument("--stiffen-at", type=float, default=None,
                        help="time [s] at which the stiffness steps to --stiffness-after")
    parser.add_argument("--stiffness-after", default=None, help="K_h after the step [N/m]")
    parser.add_argument("--grip", default=None, help="k1,b1: five-parameter arm with a grip")
    parser.add_argument("--goal", default="0.3,-0.2,0.15", help="reach [m] (from the origin)")
    parser.add_argument("--onset", type=float, default=1.0, help="motion onset [s]")
    parser.add_argument("--move-time", type=float, default=2.0, help="reach duration [s]")
    parser.add_argument("--duration", type=float, default=8.0, help="record length [s]")
    parser.add_argument("--probe-amplitude", type=float, default=0.004,
                        help="probe peak [m]; 0 disables it (default 0.004)")
    parser.add_argument("--probe-band", default="3,10", help="probe band f_lo,f_hi [Hz]")
    parser.add_argument("--probe-kind", default="multisine")
    parser.add_argument("--noise", default="ur10e", choices=("ur10e", "none"),
                        help="force-sensor noise (measured UR10e levels + drift) or none")
    parser.add_argument("--seed", type=int, default=0)


def run(args) -> int:
    from pathlib import Path

    from ...human import HumanArm, ParameterChange, simulate_interaction, task_intention
    from ...impedance import Probe
    from ...trajectories import SensorNoise
    from .._common import parse_vector, write_json

    def vec(text, name):
        v = parse_vector(text, name)
        if v.size not in (1, 3):
            raise ValueError(f"{name}: expected 1 or 3 values")
        return v if v.size == 3 else float(v[0])

    from ...outputs import make_folder

    out = make_folder(Path(args.out))
    intent = task_intention([0, 0, 0], parse_vector(args.goal, "--goal", 3), args.onset,
                            args.move_time, args.duration)
    changes = []
    if args.stiffen_at is not None:
        if args.stiffness_after is None:
            raise ValueError("--stiffen-at needs --stiffness-after")
        changes.append(ParameterChange(args.stiffen_at,
                                       stiffness=vec(args.stiffness_after, "--stiffness-after")))
    grip = None
    if args.grip:
        g = parse_vector(args.grip, "--grip", 2)
        grip = (g[0], g[1])
    noise = (SensorNoise(drift_std=0.05, seed=args.seed) if args.noise == "ur10e" else None)
    arm = HumanArm(vec(args.mass, "--mass"), vec(args.damping, "--damping"),
                   vec(args.stiffness, "--stiffness"), intention=intent, changes=changes,
                   grip=grip, noise=noise)
    probe = None
    if args.probe_amplitude > 0:
        band = parse_vector(args.probe_band, "--probe-band", 2)
        probe = Probe(amplitude=args.probe_amplitude, band=tuple(band), kind=args.probe_kind,
                      start=args.onset, seed=args.seed)
    traj = simulate_interaction(arm, args.duration, probe=probe, seed=args.seed)
    traj.to_csv(out / "human.csv")
    truth = {"truth_start": traj.meta["truth"], "truth_end": traj.meta["truth_end"],
             "changes": [{"t": args.stiffen_at, "stiffness": args.stiffness_after}]
             if changes else [],
             "model": "five-parameter (Fu et al.)" if grip else "three-parameter",
             "probe": None if probe is None else {"amplitude": probe.amplitude,
                                                   "band": list(probe.band),
                                                   "kind": probe.kind, "start": probe.start},
             "noise": args.noise, "admittance": traj.meta["admittance"],
             "onset": args.onset, "duration": args.duration}
    write_json(out / "truth.json", truth)
    print(f"human: wrote {out / 'human.csv'} ({traj.n_samples} samples) and {out / 'truth.json'}")
    return 0
