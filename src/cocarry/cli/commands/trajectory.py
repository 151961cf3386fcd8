"""``cocarry trajectory``: generate a minimum-jerk trajectory and write the project CSV."""

from __future__ import annotations

NAME = "trajectory"
HELP = "generate a minimum-jerk trajectory (thesis preset or waypoints) as a project CSV"
DESCRIPTION = """\
Generate a minimum-jerk trajectory and write it as a project CSV with exactly the columns
t,x,y,z,vx,vy,vz,ax,ay,az,fx,fy,fz (force = mass x acceleration, thesis eq. 3.8), one row per
sample from the first to the last waypoint time inclusive.

examples:
  cocarry trajectory mjt1 --out mjt1.csv
  cocarry trajectory --waypoints "0,0,0;0.3,0.1,0;0.5,0,0.2" --times "0,2,4" --out f.csv
"""


def add_arguments(parser):
    parser.add_argument("preset", nargs="?", help="thesis preset: mjt1, mjt2, mjt3 or mjt4")
    parser.add_argument("--waypoints", help='waypoints "x,y,z;x,y,z;..." [m]')
    parser.add_argument("--times", help='waypoint times "t0,t1,..." [s], strictly increasing')
    for name, what in (("v0", "start velocity [m/s]"), ("vf", "end velocity [m/s]"),
                       ("a0", "start acceleration [m/s²]"), ("af", "end acceleration [m/s²]")):
        parser.add_argument(f"--{name}", help=f'{what} "vx,vy,vz" (default 0)')
    parser.add_argument("--mass", type=float, default=1.0, help="mass for F = m a [kg] (default 1)")
    parser.add_argument("--rate", type=float, default=500.0, help="sample rate [Hz] (default 500)")
    parser.add_argument("--out", required=True, help="output CSV file")


def run(args) -> int:
    from ...errors import CocarryError
    from ...trajectories import MinimumJerkTrajectory, Trajectory, preset
    from .._common import parse_matrix, parse_vector

    if args.preset and args.waypoints:
        raise CocarryError("give either a preset or --waypoints, not both")
    if args.preset:
        if any(getattr(args, k) for k in ("times", "v0", "vf", "a0", "af")):
            raise CocarryError("--times/--v0/--vf/--a0/--af only apply with --waypoints")
        gen = preset(args.preset)
    else:
        if not args.waypoints or not args.times:
            raise CocarryError("give a preset (mjt1..mjt4) or both --waypoints and --times")
        wp = parse_matrix(args.waypoints, "--waypoints")
        if wp.shape[1] != 3:
            raise CocarryError(f"--waypoints: need 3 coordinates (x,y,z) per waypoint, got "
                               f"{wp.shape[1]}")
        t = parse_vector(args.times, "--times")
        bounds = {k: (parse_vector(getattr(args, k), f"--{k}", 3) if getattr(args, k) else None)
                  for k in ("v0", "vf", "a0", "af")}
        gen = MinimumJerkTrajectory(wp, t, **bounds)
    from ..._validation import positive

    mass = positive(args.mass, "--mass")
    rate = positive(args.rate, "--rate")
    n_intervals = gen.duration * rate
    if n_intervals < 1 - 1e-9:
        raise CocarryError(f"--rate {rate:g} Hz gives fewer than 2 samples over the "
                           f"{gen.duration:g} s trajectory")
    if abs(n_intervals - round(n_intervals)) > 1e-6:
        raise CocarryError(f"the trajectory's duration {gen.duration:g} s is not a whole number "
                           f"of samples at {rate:g} Hz, so the last waypoint time would not be a "
                           "sample: choose waypoint times on the sample grid")
    motion = gen.sample(rate)
    traj = Trajectory.from_motion(motion, mass=mass)
    path = traj.to_csv(args.out)
    print(f"wrote {path} ({traj.n_samples} samples, {traj.duration:g} s, mass {mass:g} kg)")
    return 0
