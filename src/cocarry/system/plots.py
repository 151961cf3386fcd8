"""Figures of a run folder (like thesis Figs. 6.1–6.4, plus the co-carrying signals).

Every figure has a title that says what it shows, axis labels with units and a legend; the time
axis is the simulated time in seconds. Made from the per-cycle log of a
:class:`~cocarry.system.runner.RunResult` (or a ``signals.npz`` loaded as a dict).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import AXIS_COLORS, AXIS_NAMES, plt, save

__all__ = ["FIGURES", "FIGURE_SIGNALS", "plot_run"]

FIGURES = {
    "fig6_1_compliant_pose.png": "compliant pose from the admittance controller (thesis Fig. 6.1)",
    "fig6_2_ik_joints.png": "joint targets from the inverse kinematics (thesis Fig. 6.2)",
    "fig6_3_pd_joints.png": "joint angles of the robot under the PD controller (thesis Fig. 6.3)",
    "fig6_4_end_effector.png": "end-effector pose of the simulated UR10e (thesis Fig. 6.4)",
    "human_force.png": "force the human applies to the object, and what the robot measured",
    "intention_vs_robot.png": "human's intended hand path vs the object's end; predicted vs "
                              "actual TCP",
    "impedance.png": "admittance parameters in use vs the simulated human's true impedance",
    "energy_tank.png": "energy tank level and TCP speed against its limit",
}

FIGURE_SIGNALS: dict[str, tuple[str, ...]] = {
    "fig6_1_compliant_pose": ("p_c", "q_c"),
    "fig6_2_ik_joints": ("q_ik",),
    "fig6_3_pd_joints": ("q",),
    "fig6_4_end_effector": ("tcp", "tcp_quat"),
    "human_force": ("human_force", "force", "torque", "wrench_raw"),
    "intention_vs_robot": ("hand_intended", "hand", "x_hat", "p_d"),
    "impedance": ("adm_mass", "adm_damping", "adm_stiffness", "human_mass", "human_damping",
                  "human_stiffness"),
    "energy_tank": ("tank", "speed_limited", "ctrl_us"),
}
"""Figure (the stem of its file in :data:`FIGURES`) -> the log entries it shows; the grouping of
the signals in a Rerun recording (:mod:`cocarry.system.rerun_log`). ``torque``/``wrench_raw``
(with the forces), ``speed_limited`` and ``ctrl_us`` (with the tank: the safety clamp's activity
and the controller's time per cycle) are not drawn in the PNG figures."""


def _euler_deg(quat: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    # offline plotting only (the 500 Hz loop never calls scipy's Rotation)
    xyzw = np.column_stack([quat[:, 1:], quat[:, 0]])
    return np.unwrap(Rotation.from_quat(xyzw).as_euler("xyz"), axis=0) * 180 / np.pi


def _axes3(ax, t, data, label, styles=None, names=AXIS_NAMES, lw=1.4):
    for i in range(data.shape[1]):
        ax.plot(t, data[:, i], color=AXIS_COLORS[i % 3], lw=lw,
                label=f"{label} {names[i]}" if label else names[i], **(styles or {}))


def _finish(fig, axes, title):
    for ax in np.atleast_1d(axes):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _pose_fig(t, pos, quat, title):
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    _axes3(axes[0], t, pos, "")
    axes[0].set_ylabel("position [m]")
    _axes3(axes[1], t, _euler_deg(quat), "", names=("roll (x)", "pitch (y)", "yaw (z)"))
    axes[1].set_ylabel("orientation, XYZ Euler [deg]")
    return _finish(fig, axes, title)


def _joint_fig(t, q, title):
    fig, ax = plt.subplots(1, 1, figsize=(9, 4.2))
    names = ("base", "shoulder", "elbow", "wrist 1", "wrist 2", "wrist 3")
    colors = ("tab:red", "tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:brown")
    for j in range(6):
        ax.plot(t, q[:, j], color=colors[j], lw=1.4, label=names[j])
    ax.set_ylabel("joint angle [rad]")
    return _finish(fig, ax, title)


def plot_run(result, out: str | Path) -> list[Path]:
    """Write the figures of :data:`FIGURES` into ``out``; returns their paths."""
    out = Path(out)
    L = result.log if hasattr(result, "log") else result
    name = result.scenario.name if hasattr(result, "scenario") else "run"
    t = L["t"]
    paths = []
    paths.append(save(_pose_fig(t, L["p_c"], L["q_c"],
                                f"{name}: compliant pose p_c, q_c (admittance output)"),
                      out / "fig6_1_compliant_pose.png"))
    paths.append(save(_joint_fig(t, L["q_ik"], f"{name}: inverse-kinematics joint targets"),
                      out / "fig6_2_ik_joints.png"))
    paths.append(save(_joint_fig(t, L["q"], f"{name}: joint angles under PD + gravity "
                                 "compensation"), out / "fig6_3_pd_joints.png"))
    paths.append(save(_pose_fig(t, L["tcp"], L["tcp_quat"],
                                f"{name}: end-effector (TCP) pose of the simulated UR10e"),
                      out / "fig6_4_end_effector.png"))

    # human force
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    _axes3(axes[0], t, L["human_force"], "human")
    axes[0].plot(t, np.linalg.norm(L["human_force"], axis=1), color="k", lw=1.0, label="|f|")
    axes[0].set_ylabel("human → object [N]")
    _axes3(axes[1], t, L["force"], "robot (compensated, filtered)", lw=1.0)
    axes[1].set_ylabel("robot's measured force [N]")
    paths.append(save(_finish(fig, axes, f"{name}: interaction force (top: truth at the human's "
                              "hand; bottom: the controller's input)"),
                      out / "human_force.png"))

    # intention vs robot: displacements from the start, one panel per axis
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7.5))
    h0, p0 = L["hand_intended"][0], L["tcp"][0]
    pd_moves = np.ptp(L["p_d"], axis=0).max() > 1e-6
    H = result.scenario["predictor"]["horizon"] if hasattr(result, "scenario") else 0
    dt_log = float(np.median(np.diff(t))) if len(t) > 1 else 0.002
    for i, ax in enumerate(axes):
        ax.plot(t, L["hand_intended"][:, i] - h0[i], "k--", lw=1.4, label="human's intention")
        ax.plot(t, L["hand"][:, i] - h0[i], color="tab:red", lw=1.2,
                label="object end at the hand")
        ax.plot(t, L["tcp"][:, i] - p0[i], color="tab:blue", lw=1.2, label="robot TCP")
        # the y range of the motion itself: a predictor's transient outliers (an ARX refit on
        # a still window can forecast metres; the pipeline clamps its lead) must not squash it
        shown = [L["hand_intended"][:, i] - h0[i], L["hand"][:, i] - h0[i],
                 L["tcp"][:, i] - p0[i]] + ([L["p_d"][:, i] - p0[i]] if pd_moves else [])
        lo = min(float(np.nanmin(y)) for y in shown)
        hi = max(float(np.nanmax(y)) for y in shown)
        pad = 0.08 * max(hi - lo, 0.01)
        if "x_hat" in L and np.isfinite(L["x_hat"]).any():
            # the prediction of x(t + H) drawn at t + H, where it can be compared with the TCP
            lead = H * dt_log
            xh = L["x_hat"][:, i] - p0[i]
            out_of_range = int(np.sum((xh < lo - pad) | (xh > hi + pad)))
            note = f", {out_of_range} samples off the scale" if out_of_range else ""
            ax.plot(t + lead, xh, color="tab:orange", ls="--", lw=1.0,
                    label=f"predicted TCP x̂, drawn {1000 * lead:.0f} ms later{note}")
        if pd_moves:
            ax.plot(t, L["p_d"][:, i] - p0[i], color="tab:green", ls=":", lw=1.4,
                    label="desired position p_d (admittance)")
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"Δ{AXIS_NAMES[i]} [m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, [lb.rsplit(", ", 1)[0] if "samples off" in lb else lb for lb in labels],
               loc="upper center", ncol=3, fontsize=8, bbox_to_anchor=(0.5, 0.955))
    for ax in axes:         # per-axis note of clipped prediction samples, if any
        for line in ax.get_lines():
            if "samples off" in line.get_label():
                ax.text(0.01, 0.95, line.get_label().rsplit(", ", 1)[1].replace(
                    "samples off the scale", "x̂ samples off the scale (clipped)"),
                    transform=ax.transAxes, fontsize=8, color="tab:orange", va="top",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
    fig.suptitle(f"{name}: human intention vs robot (displacement from the start)")
    fig.tight_layout(rect=(0, 0, 1, 0.91))
    paths.append(save(fig, out / "intention_vs_robot.png"))

    # impedance
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 8))
    for ax, key, hkey, unit in ((axes[0], "adm_mass", "human_mass", "mass [kg]"),
                                (axes[1], "adm_damping", "human_damping", "damping [N·s/m]"),
                                (axes[2], "adm_stiffness", "human_stiffness",
                                 "stiffness [N/m]")):
        _axes3(ax, t, L[key], "admittance")
        _axes3(ax, t, L[hkey], "human (true)", styles={"ls": ":"}, lw=1.2)
        ax.set_ylabel(unit)
    paths.append(save(_finish(fig, axes, f"{name}: estimated / used impedance vs the human's "
                              "true impedance"), out / "impedance.png"))

    # energy tank + speed
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5))
    axes[0].plot(t, L["tank"], color="tab:purple", lw=1.4, label="tank energy")
    axes[0].set_ylabel("energy [J]")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.002
    speed = np.linalg.norm(np.gradient(L["tcp"], dt, axis=0), axis=1) if len(t) > 2 else \
        np.zeros(len(t))
    axes[1].plot(t, speed, color="k", lw=1.2, label="TCP speed")
    lim = getattr(result, "metrics", {}).get("tcp_speed_limit")
    if lim:
        axes[1].axhline(lim, color="tab:red", ls="--", label=f"limit {lim:g} m/s")
    axes[1].set_ylabel("speed [m/s]")
    paths.append(save(_finish(fig, axes, f"{name}: energy tank and TCP speed"),
                      out / "energy_tank.png"))
    return paths
