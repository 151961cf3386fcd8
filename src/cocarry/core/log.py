"""The per-cycle log of a run: one declaration of its entries, CSV columns and meaning.

:data:`SIGNALS` declares every logged entry: its columns in ``signals.csv`` (project CSV: ``t``,
``x, y, z``, ``fx..``, ``qw..``, ``tx..``, ``q1..q6`` then the extras), unit, frame, source
(ground truth, sensor, controller, command) and meaning; :data:`COLUMNS` is its column part and
:data:`LOG` the same as a layout of one row, which the compiled loop
(:mod:`cocarry.core.driver`) fills.
"""

from __future__ import annotations

from typing import NamedTuple

from .layout import Layout

__all__ = ["COLUMNS", "LOG", "SIGNALS", "SOURCES", "TIME", "Signal"]


class Signal(NamedTuple):
    """One logged entry: its CSV ``columns``, ``unit``, ``frame`` (base, joint or — for
    scalars), ``source`` (:data:`SOURCES`) and what it means."""

    columns: tuple[str, ...]
    unit: str
    frame: str
    source: str
    meaning: str


SOURCES = {
    "truth": "the simulated world's ground truth (the controller never sees it; NaN or "
             "absent on the real robot)",
    "sensor": "measured by the robot / the F/T sensor as the backend reads it",
    "controller": "computed by the controller this cycle (what it used)",
    "command": "what was sent towards the robot",
}
"""The ``source`` of a :class:`Signal`."""

SIGNALS: dict[str, Signal] = {
    "tcp": Signal(("x", "y", "z"), "m", "base", "sensor",
                  "measured TCP position (the flange, where the object is held)"),
    "force": Signal(("fx", "fy", "fz"), "N", "base", "controller",
                    "external force on the tool after payload compensation and the low-pass "
                    "filter: what the predictor, estimator and admittance saw"),
    "tcp_quat": Signal(("qw", "qx", "qy", "qz"), "1", "base", "sensor",
                       "measured TCP orientation, unit quaternion [w, x, y, z] (tool to base)"),
    "torque": Signal(("tx", "ty", "tz"), "N·m", "base", "controller",
                     "external torque on the tool about the TCP after payload compensation and "
                     "the low-pass filter"),
    "q": Signal(tuple(f"q{i}" for i in range(1, 7)), "rad", "joint", "sensor",
                "measured joint angles (base to wrist 3)"),
    "wrench_raw": Signal(("fx_raw", "fy_raw", "fz_raw", "tx_raw", "ty_raw", "tz_raw"),
                         "N, N·m", "base", "sensor",
                         "external wrench on the tool at the TCP as read (object weight, "
                         "sensor noise and bias included), before compensation"),
    "p_c": Signal(("pc_x", "pc_y", "pc_z"), "m", "base", "command",
                  "compliant TCP position: the admittance's output after the safety limits"),
    "q_c": Signal(("qc_w", "qc_x", "qc_y", "qc_z"), "1", "base", "command",
                  "compliant TCP orientation, unit quaternion [w, x, y, z]"),
    "p_d": Signal(("pd_x", "pd_y", "pd_z"), "m", "base", "controller",
                  "desired position of the admittance law (the spring K's anchor; moved by "
                  "the predicted velocity, docs/system.md)"),
    "x_hat": Signal(("xhat_x", "xhat_y", "xhat_z"), "m", "base", "controller",
                    "the predictor's raw prediction of the TCP position horizon samples ahead "
                    "(NaN without a predictor)"),
    "q_ik": Signal(tuple(f"qik_{i}" for i in range(1, 7)), "rad", "joint", "command",
                   "joint target of the simulated robot's IK for the compliant pose"),
    "hand": Signal(("hand_x", "hand_y", "hand_z"), "m", "base", "truth",
                   "position of the object's human end (where the simulated hand holds it)"),
    "hand_intended": Signal(("hint_x", "hint_y", "hint_z"), "m", "base", "truth",
                            "the simulated human's intended hand position"),
    "human_force": Signal(("fh_x", "fh_y", "fh_z"), "N", "base", "truth",
                          "force of the human's hand on the object"),
    "adm_mass": Signal(("M_x", "M_y", "M_z"), "kg", "base", "controller",
                       "admittance mass used this cycle (per axis; after the energy tank)"),
    "adm_damping": Signal(("D_x", "D_y", "D_z"), "N·s/m", "base", "controller",
                          "admittance damping used this cycle (the estimator's or the "
                          "configured one, after the energy tank)"),
    "adm_stiffness": Signal(("K_x", "K_y", "K_z"), "N/m", "base", "controller",
                            "admittance stiffness used this cycle (after the energy tank)"),
    "human_mass": Signal(("Mh_x", "Mh_y", "Mh_z"), "kg", "base", "truth",
                         "the simulated arm's mass (diagonal)"),
    "human_damping": Signal(("Dh_x", "Dh_y", "Dh_z"), "N·s/m", "base", "truth",
                            "the simulated arm's damping (diagonal)"),
    "human_stiffness": Signal(("Kh_x", "Kh_y", "Kh_z"), "N/m", "base", "truth",
                              "the simulated arm's stiffness (diagonal)"),
    "tank": Signal(("tank",), "J", "—", "controller", "energy in the admittance's passivity "
                   "tank"),
    "speed_limited": Signal(("speed_limited",), "1", "—", "controller",
                            "1 when the speed or acceleration limit clamped the command"),
    "ctrl_us": Signal(("ctrl_us",), "µs", "—", "controller",
                      "time the compiled controller took this cycle"),
}
"""Every logged entry (the data dictionary; docs/api.md renders it). The order is the column
order of ``signals.csv`` after ``t``."""

TIME = Signal(("t",), "s", "—", "sensor", "time of the cycle's state (0 at the start)")
"""The ``t`` column."""

COLUMNS: dict[str, tuple[str, ...]] = {name: s.columns for name, s in SIGNALS.items()}
"""name -> its columns in ``signals.csv`` (from :data:`SIGNALS`)."""

LOG = Layout("log", t=1, **{name: len(cols) for name, cols in COLUMNS.items()})
"""One row of the log (``t`` first, then :data:`COLUMNS` in order)."""
