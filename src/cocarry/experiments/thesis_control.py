"""``cocarry experiment thesis-control``: thesis Figs. 4.3–4.5 and 4.7–4.9 on the MuJoCo UR10e.

Admittance test (§4.1): constant desired pose and eq. 4.6 parameters, a step force and torque
between 1 s and 2 s (Fig. 4.3), the compliant position/orientation (Fig. 4.4) and the joint
angles that realise it (Fig. 4.5, inverse kinematics of every compliant pose). PD test (§4.2):
the same with no torque, the compliant pose through the per-cycle IK (Fig. 4.7), the joint PD with
online gravity compensation on the simulated arm (Fig. 4.8, thesis gains) and the resulting
end-effector pose (Fig. 4.9). The thesis does not print the step amplitudes; we use 5 N per axis
and 0.5 N·m per axis (options). As in the thesis, no safety limits act in this test.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..outputs import make_folder, write_text

NAME = "thesis-control"
HELP = "reproduce thesis Figs. 4.3-4.5 and 4.7-4.9 (admittance, IK, PD + gravity) as PNGs"
DESCRIPTION = __doc__

EQ46 = dict(mass=3.0, damping=13.4164, stiffness=15.0, rot_mass=1.5, rot_damping=6.4807,
            rot_stiffness=7.0)
P_D = np.array([-0.25, 0.0, 0.25])
RPY_D = np.array([np.pi / 2, 0.0, 0.0])


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="runs/thesis-control", help="output folder")
    parser.add_argument("--force", type=float, default=5.0, help="step force per axis [N]")
    parser.add_argument("--torque", type=float, default=0.5, help="step torque per axis [N m]")
    parser.add_argument("--duration", type=float, default=5.0, help="test length [s]")
    parser.add_argument("--pd", choices=("thesis", "tuned"), default="thesis",
                        help="PD gains for Figs. 4.7-4.9 (thesis gains or JointPD.tuned)")
    parser.add_argument("--feedforward", action="store_true",
                        help="PD with IK joint-velocity feedforward (not in the thesis)")
    parser.add_argument("--checks", action="store_true",
                        help="also measure the issue's acceptance numbers (step-response error, "
                        "energy tank, IK success, drift, singularity; ~30 s) into checks.md")


def _no_limits():
    from ..control import SafetyLimits

    return SafetyLimits(max_speed=None, max_angular_speed=None, max_acceleration=None,
                        max_angular_acceleration=None, workspace_min=None, workspace_max=None,
                        reach_start=None, inner_start=None, w_threshold=None)


def run_admittance_test(force=5.0, torque=0.5, duration=5.0, dt=0.002):
    """Figs. 4.3–4.5 data: time, wrench (n, 6), compliant position (n, 3), quaternion (n, 4),
    joints (n, 6) from a converged IK of every compliant pose."""
    from ..control import AdmittanceController
    from ..control._math import euler_xyz_to_quat, quat_to_mat
    from ..robot.kinematics import IKSolver, RobotModel

    q_d = euler_xyz_to_quat(RPY_D)
    ctrl = AdmittanceController(**EQ46, dt=dt)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    on = (t >= 1.0) & (t < 2.0)
    wrench = np.zeros((n, 6))
    wrench[on, :3] = force
    wrench[on, 3:] = torque
    pos, quat, joints = np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 6))
    ik = IKSolver(RobotModel(), tol_position=1e-9, tol_orientation=1e-9, damping="error",
                  lambda_min=1e-6)
    from ..robot import ur10e

    T0 = np.eye(4)
    T0[:3, :3] = quat_to_mat(q_d)
    T0[:3, 3] = P_D
    q = ur10e.inverse_kinematics(T0, ur10e.HOME)
    for i in range(n):
        pos[i], quat[i] = ctrl.step(wrench[i, :3], wrench[i, 3:], P_D, q_d)
        q = ik.solve(pos[i], quat_to_mat(quat[i]), q, max_iterations=50).q
        joints[i] = q
    return t + dt, wrench, pos, quat, joints


def run_pd_test(force=5.0, duration=5.0, dt=0.002, gains="thesis", feedforward=False):
    """Figs. 4.7–4.9 data: IK joints, plant joints, plant flange pose, compliant pose."""
    from ..control import AdmittanceController, ControlStack, JointPD
    from ..control._math import euler_xyz_to_quat, mat_to_quat, quat_to_mat
    from ..robot import ur10e
    from ..robot import ur10e_model as um
    from ..robot.kinematics import RobotModel
    from ..robot.plant import Plant

    q_d = euler_xyz_to_quat(RPY_D)
    model = um.load_model()
    pd = JointPD(RobotModel(model)) if gains == "thesis" else JointPD.tuned(RobotModel(model))
    stack = ControlStack(AdmittanceController(**EQ46, dt=dt, limits=_no_limits()), model=model,
                         pd=pd, velocity_feedforward=feedforward)
    T0 = np.eye(4)
    T0[:3, :3] = quat_to_mat(q_d)
    T0[:3, 3] = P_D
    q0 = ur10e.inverse_kinematics(T0, ur10e.HOME)
    plant = Plant(um.load_model(), dt=dt)
    plant.reset(q0)
    stack.reset(q0)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    out = {k: np.empty((n, m)) for k, m in (("q_ik", 6), ("q", 6), ("p_c", 3), ("q_c", 4),
                                            ("p", 3), ("quat", 4), ("tau", 6))}
    for i in range(n):
        f = np.full(3, force) if 1.0 <= t[i] < 2.0 else np.zeros(3)
        tau = stack.step(f, np.zeros(3), P_D, q_d, plant.q, plant.qd)
        plant.step(tau)
        out["tau"][i] = tau
        out["q_ik"][i] = stack.q_ik
        out["q"][i] = plant.q
        out["p_c"][i] = stack.admittance.p_c
        out["q_c"][i] = stack.admittance.q_c
        p, R = plant.site_pose()
        out["p"][i] = p
        out["quat"][i] = mat_to_quat(R)
    out["t"] = t + dt
    return out


def _step_response(m, d, k, tau):
    """Unit-force step response of m x'' + d x' + k x = 1 (closed form), tau >= 0."""
    tau = np.maximum(tau, 0.0)
    wn, z = np.sqrt(k / m), d / (2 * np.sqrt(m * k))
    if abs(z - 1) < 1e-12:
        return (1 - np.exp(-wn * tau) * (1 + wn * tau)) / k
    wd = wn * np.sqrt(1 - z * z)
    return (1 - np.exp(-z * wn * tau) * (np.cos(wd * tau) + z * wn / wd * np.sin(wd * tau))) / k


def acceptance_checks(seed: int = 0) -> list[str]:
    """Measure the issue-5 acceptance numbers; returns Markdown table rows."""
    from ..control import AdmittanceController, ControlStack, EnergyTank, JointPD
    from ..control._math import mat_to_quat, quat_conj, quat_mul, quat_to_rotvec
    from ..errors import CocarryError
    from ..robot import ur10e
    from ..robot import ur10e_model as um
    from ..robot.kinematics import RobotModel
    from ..robot.plant import Plant

    rows = []
    dt, n_on, n_off, n = 0.002, 500, 1000, 2500
    t = (np.arange(n) + 1) * dt
    q_d = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    for zeta in (1.0, 0.3):
        m, k, mo, ko = 3.0, 15.0, 1.5, 7.0
        d, do = 2 * zeta * np.sqrt(m * k), 2 * zeta * np.sqrt(mo * ko)
        c = AdmittanceController(mass=m, damping=d, stiffness=k, rot_mass=mo, rot_damping=do,
                                 rot_stiffness=ko, dt=dt)
        fdir = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
        x, th = np.empty(n), np.empty(n)
        for i in range(n):
            on = n_on <= i < n_off
            p, q = c.step(10.0 * fdir * on, 0.1 * fdir * on, P_D, q_d)
            x[i] = (p - P_D) @ fdir
            th[i] = quat_to_rotvec(quat_mul(q, quat_conj(q_d))) @ fdir
        xa = 10.0 * (_step_response(m, d, k, t - n_on * dt)
                     - _step_response(m, d, k, t - n_off * dt))
        ta = 0.1 * (_step_response(mo, do, ko, t - n_on * dt)
                    - _step_response(mo, do, ko, t - n_off * dt))
        rows.append(f"| step response vs closed form, zeta={zeta:g}: max rel. error translation / "
                    f"rotation | {np.abs(x - xa).max() / np.abs(xa).max():.1e} / "
                    f"{np.abs(th - ta).max() / np.abs(ta).max():.1e} |")
        if zeta == 1.0:
            rows.append(f"| critically damped: min offset after release (< 0 = overshoot) "
                        f"[m] / [rad] | {x[n_off:].min():.1e} / {th[n_off:].min():.1e} |")
    # rotational spring 2 E^T K_o eps (not eq. 4.3's printed 2 E K_o eps): passive for an
    # anisotropic K_o; undamped it must conserve 1/2 w^T M_o w + 2 eps^T K_o eps
    ax = np.ones(3) / np.sqrt(3)
    c = AdmittanceController(np.eye(3), 10, 15, 0.05, 0.0, np.diag([1.0, 10.0, 50.0]), dt=dt,
                             tank=None)
    c.reset(position=np.zeros(3), quat=np.r_[np.cos(0.5), np.sin(0.5) * ax],
            desired_position=np.zeros(3), desired_quat=[1, 0, 0, 0])
    e0, dev = c.energy(), 0.0
    for _ in range(5000):
        c.step(np.zeros(3), np.zeros(3), np.zeros(3), [1, 0, 0, 0])
        dev = max(dev, abs(c.energy() - e0))
    rows.append(f"| undamped rotation, K_o = diag(1, 10, 50), 1 rad start, 10 s: energy "
                f"{e0:.2f} J, max rel. deviation | {dev / e0:.1e} |")
    for label, tank in (("without tank", None), ("with tank", EnergyTank())):
        c = AdmittanceController(**EQ46, dt=dt, tank=tank)
        c.damping = -20.0
        xs = []
        for i in range(5000):
            p, _ = c.step(np.array([10.0, 0, -5.0]) * (i < 50), np.zeros(3), P_D, q_d)
            xs.append(np.linalg.norm(p - P_D))
        extra = "" if tank is None else f", fallback cycles {tank.n_fallback}"
        rows.append(f"| damping -20 N s/m, 0.1 s push, {label}: max / final offset [m] | "
                    f"{max(xs):.3g} / {xs[-1]:.3g}{extra} |")
    rng = np.random.default_rng(seed)
    ok = 0
    for q in rng.uniform(-np.pi, np.pi, (500, 6)):
        T = ur10e.forward_kinematics(q)
        try:
            s_ = ur10e.inverse_kinematics(T, rng.uniform(-np.pi, np.pi, 6))
            ok += bool(np.allclose(ur10e.forward_kinematics(s_), T, atol=1e-8))
        except CocarryError:
            pass
    rows.append(f"| IK from random seeds on random reachable poses: converged (1e-8) | "
                f"{ok}/500 |")
    model = um.load_model(payload_mass=2.0, payload_com=[0, 0, 0.08])
    plant, pd = Plant(model), JointPD(RobotModel(model))
    worst = 0.0
    for q0 in ur10e.HOME + rng.uniform(-1, 1, (20, 6)) * [2.5, 0.9, 1.2, 1.5, 1.5, 3.0]:
        plant.reset(q0)
        p0, _ = plant.site_pose()
        for _ in range(5000):
            plant.step(pd.torque(q0, plant.q, plant.qd))
        worst = max(worst, float(np.linalg.norm(plant.site_pose()[0] - p0)))
    rows.append(f"| drift, zero PD error, 10 s, worst of 20 poses (2 kg tool) [m] | {worst:.1e} |")
    qa = np.array([0.0, -1.4, 1.6, -1.8, 0.3, 0.0])
    qb = np.array([0.0, -1.4, 1.6, -1.8, -0.3, 0.0])
    st = ControlStack(AdmittanceController(**EQ46, dt=dt))
    plant = Plant()
    plant.reset(qa)
    st.reset(qa)
    qp, ratio, wmin = st.q_ik.copy(), 0.0, np.inf
    for i in range(2000):
        T = ur10e.forward_kinematics((1 - min(1, i / 1500)) * qa + min(1, i / 1500) * qb)
        tau = st.step(np.zeros(3), np.zeros(3), T[:3, 3], mat_to_quat(T[:3, :3]), plant.q,
                      plant.qd)
        plant.step(tau)
        ratio = max(ratio, float(np.max(np.abs(st.q_ik - qp) / dt / ur10e.MAX_JOINT_SPEED)))
        qp = st.q_ik.copy()
        wmin = min(wmin, st.manipulability)
    rows.append(f"| through the wrist singularity (min manipulability {wmin:.1e}): max IK "
                f"joint speed / UR limit | {ratio:.2f} |")
    return rows


def _plot_xyz(ax, t, y, labels, ylabel, styles=None):
    from ..plotting import AXIS_COLORS

    kw = {"lw": 1.4, **(styles or {})}
    for j in range(y.shape[1]):
        ax.plot(t, y[:, j], color=AXIS_COLORS[j % 3], label=labels[j] or None, **kw)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def _joint_plot(t, q, title, path):
    import matplotlib.pyplot as plt

    from ..plotting import save

    fig, ax = plt.subplots(figsize=(9, 3.6))
    for j in range(6):
        ax.plot(t, q[:, j], lw=1.4, label=f"q{j + 1}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [rad]")
    ax.grid(alpha=0.3)
    ax.legend(ncol=6, fontsize=8, loc="upper right")
    ax.set_title(title)
    return save(fig, path)


def run(args) -> int:
    import matplotlib.pyplot as plt

    from ..control._math import quat_to_euler_xyz
    from ..plotting import save
    from ..robot.ur10e_model import MAX_TORQUE

    out = Path(args.out)
    make_folder(out)
    t0 = time.perf_counter()
    t, wrench, pos, quat, joints = run_admittance_test(args.force, args.torque, args.duration)
    rpy = np.unwrap(quat_to_euler_xyz(quat), axis=0)

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    _plot_xyz(axes[0], t, wrench[:, :3], ["fx", "fy", "fz"], "force [N]")
    _plot_xyz(axes[1], t, wrench[:, 3:], ["τx", "τy", "τz"], "torque [N·m]")
    axes[0].legend(ncol=3, fontsize=8)
    axes[1].legend(ncol=3, fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Fig. 4.3: step force and torque applied to the admittance controller")
    files = [save(fig, out / "fig4_3_wrench.png")]

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    _plot_xyz(axes[0], t, pos, ["x", "y", "z"], "compliant position [m]")
    _plot_xyz(axes[1], t, rpy, ["roll", "pitch", "yaw"], "orientation (RPY) [rad]")
    axes[0].legend(ncol=3, fontsize=8)
    axes[1].legend(ncol=3, fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Fig. 4.4: compliant pose, eq. 4.6 parameters (critically damped)")
    files.append(save(fig, out / "fig4_4_compliant_pose.png"))
    files.append(_joint_plot(t, joints, "Fig. 4.5: joint angles realising the compliant pose "
                             "(IK of every sample)", out / "fig4_5_joints.png"))

    r = run_pd_test(args.force, args.duration, gains=args.pd, feedforward=args.feedforward)
    tp = r["t"]
    files.append(_joint_plot(tp, r["q_ik"], "Fig. 4.7: IK joint targets (per-cycle DLS, "
                             "warm-started)", out / "fig4_7_ik_joints.png"))
    files.append(_joint_plot(tp, r["q"], f"Fig. 4.8: joints of the simulated UR10e under PD + "
                             f"online gravity compensation ({args.pd} gains)",
                             out / "fig4_8_pd_joints.png"))
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    _plot_xyz(axes[0], tp, r["p"], ["x", "y", "z"], "end-effector position [m]")
    _plot_xyz(axes[0], tp, r["p_c"], ["x (compliant)", "y (compliant)", "z (compliant)"],
              "end-effector position [m]", styles={"ls": "--", "lw": 1.0})
    rpy_ee = np.unwrap(quat_to_euler_xyz(r["quat"]), axis=0)
    rpy_c = np.unwrap(quat_to_euler_xyz(r["q_c"]), axis=0)
    _plot_xyz(axes[1], tp, rpy_ee, ["roll", "pitch", "yaw"], "orientation (RPY) [rad]")
    _plot_xyz(axes[1], tp, rpy_c, ["", "", ""], "orientation (RPY) [rad]",
              styles={"ls": "--", "lw": 1.0})
    axes[0].legend(ncol=2, fontsize=7)
    axes[1].legend(ncol=3, fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Fig. 4.9: end-effector pose of the simulated UR10e (solid) vs compliant "
                 "frame (dashed)")
    files.append(save(fig, out / "fig4_9_ee_pose.png"))

    err = np.linalg.norm(r["p"] - r["p_c"], axis=1)
    jerr = np.abs(r["q"] - r["q_ik"]).max(axis=1)
    lines = [
        "# thesis-control: Figs. 4.3–4.5 and 4.7–4.9",
        "",
        f"Step {args.force:g} N per axis (and {args.torque:g} N·m per axis for Figs. 4.3–4.5) "
        f"between 1 s and 2 s; eq. 4.6 parameters; p_d = {P_D.tolist()} m, RPY_d = "
        "[π/2, 0, 0]; PD gains: " + args.pd
        + (", with joint-velocity feedforward." if args.feedforward else "."),
        "",
        "| quantity | value |",
        "|---|---|",
        f"| peak compliant offset per axis [m] | {np.abs(pos - P_D).max():.4f} |",
        f"| compliant offset at the end [m] | {np.abs(pos[-1] - P_D).max():.2e} |",
        f"| min offset after release (overshoot if < 0) [m] | "
        f"{(pos[t >= 2.0] - P_D).min():.2e} |",
        f"| end-effector vs compliant position, RMS / max [mm] | "
        f"{1e3 * np.sqrt(np.mean(err ** 2)):.2f} / {1e3 * err.max():.2f} |",
        f"| joint tracking error q - q_IK, max [rad] | {jerr.max():.4f} |",
        f"| end-effector error at the end [mm] | {1e3 * err[-1]:.3f} |",
        f"| max abs(tau) / torque limit | {np.max(np.abs(r['tau']) / MAX_TORQUE):.2f} |",
        "",
        "Figures: " + ", ".join(p.name for p in files),
    ]
    write_text(out / "thesis_control.md", "\n".join(lines) + "\n")
    for line in lines[4:13]:
        print(line)
    if args.checks:
        rows = ["# Issue-5 acceptance checks", "", "| check | value |", "|---|---|",
                *acceptance_checks()]
        write_text(out / "checks.md", "\n".join(rows) + "\n")
        print("\n".join(rows[2:]))
    print(f"thesis-control: wrote {len(files)} figures and thesis_control.md to {out} in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0
