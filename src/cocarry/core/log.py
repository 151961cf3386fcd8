"""The per-cycle log of a run: one declaration of its entries and CSV columns.

:data:`COLUMNS` names every logged entry and its columns in ``signals.csv`` (project CSV: ``t``,
``x, y, z``, ``fx..``, ``qw..``, ``tx..``, ``q1..q6`` then the extras); :data:`LOG` is the same
as a layout of one row, which the compiled loop (:mod:`cocarry.core.driver`) fills.
"""

from __future__ import annotations

from .layout import Layout

__all__ = ["COLUMNS", "LOG"]

COLUMNS: dict[str, tuple[str, ...]] = {
    "tcp": ("x", "y", "z"),                               # measured TCP position [m]
    "force": ("fx", "fy", "fz"),                          # compensated + filtered force [N]
    "tcp_quat": ("qw", "qx", "qy", "qz"),                 # measured TCP orientation
    "torque": ("tx", "ty", "tz"),                         # compensated + filtered torque [N·m]
    "q": ("q1", "q2", "q3", "q4", "q5", "q6"),            # measured joints [rad]
    "wrench_raw": ("fx_raw", "fy_raw", "fz_raw", "tx_raw", "ty_raw", "tz_raw"),
    "p_c": ("pc_x", "pc_y", "pc_z"),                      # compliant position (admittance)
    "q_c": ("qc_w", "qc_x", "qc_y", "qc_z"),              # compliant orientation
    "p_d": ("pd_x", "pd_y", "pd_z"),                      # desired position of the admittance
    "x_hat": ("xhat_x", "xhat_y", "xhat_z"),              # raw prediction of x(t + H) (nan: none)
    "q_ik": ("qik_1", "qik_2", "qik_3", "qik_4", "qik_5", "qik_6"),   # IK joint target [rad]
    "hand": ("hand_x", "hand_y", "hand_z"),               # object's human end [m]
    "hand_intended": ("hint_x", "hint_y", "hint_z"),      # human's intended hand position [m]
    "human_force": ("fh_x", "fh_y", "fh_z"),              # force human -> object (truth) [N]
    "adm_mass": ("M_x", "M_y", "M_z"),                    # admittance parameters used
    "adm_damping": ("D_x", "D_y", "D_z"),
    "adm_stiffness": ("K_x", "K_y", "K_z"),
    "human_mass": ("Mh_x", "Mh_y", "Mh_z"),               # true human impedance (diagonal)
    "human_damping": ("Dh_x", "Dh_y", "Dh_z"),
    "human_stiffness": ("Kh_x", "Kh_y", "Kh_z"),
    "tank": ("tank",),                                    # energy tank [J]
    "speed_limited": ("speed_limited",),                  # 1 when the safety clamp acted
    "ctrl_us": ("ctrl_us",),                              # controller time this cycle [µs]
}

LOG = Layout("log", t=1, **{name: len(cols) for name, cols in COLUMNS.items()})
"""One row of the log (``t`` first, then :data:`COLUMNS` in order)."""
