"""Figures shared by commands and experiments (matplotlib, non-interactive ``Agg`` backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
AXIS_NAMES = ("x", "y", "z")

__all__ = ["AXIS_COLORS", "AXIS_NAMES", "plot_trajectory", "save"]


def save(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save ``fig`` to ``path`` (creating folders, atomically: :mod:`cocarry.outputs`) and close
    it; the format follows the suffix."""
    from .outputs import atomic_path

    p = Path(path)
    try:
        with atomic_path(p) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=p.suffix.lstrip(".") or None)
    finally:
        plt.close(fig)
    return p


def plot_trajectory(traj, path: str | Path | None = None, title: str | None = None):
    """Position, velocity, acceleration (and force when present) per axis against time.

    Like the thesis' Figure 3.2: one row per quantity, the three axes in red/green/blue. Velocity
    and acceleration are differentiated from the position when the trajectory lacks them.
    Returns the figure, or the saved path when ``path`` is given.
    """
    if traj.n_samples >= 3 and (traj.velocity is None or traj.acceleration is None):
        traj = traj.with_derivatives()
    rows = [("position", "position [m]"), ("velocity", "velocity [m/s]"),
            ("acceleration", "acceleration [m/s²]")]
    if traj.force is not None:
        rows.append(("force", "force [N]"))
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(9, 2.2 * len(rows) + 0.6))
    for ax, (name, label) in zip(np.atleast_1d(axes), rows, strict=True):
        data = getattr(traj, name)
        for i in range(data.shape[1]):
            ax.plot(traj.t, data[:, i], color=AXIS_COLORS[i % 3], lw=1.4,
                    label=AXIS_NAMES[i] if i < 3 else str(i))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", ncol=3, fontsize=9)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        return save(fig, path)
    return fig
