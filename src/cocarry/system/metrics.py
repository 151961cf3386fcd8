"""Run metrics (the exact keys of every ``metrics.json``).

``rms_interaction_force``  RMS over the run of the norm of the force the human applies to the
                           object [N] (the hand's force sensor, ground truth, not the robot's)
``peak_interaction_force`` its maximum [N]
``rms_tracking_error``     RMS of the distance between the human's intended hand position and
                           the actual position of the object's human end [m]
``max_tcp_speed``          maximum measured TCP speed [m/s]
``min_energy_tank``        minimum energy-tank level [J]
``stable``                 nothing diverged: all signals finite, no limit fault (force,
                           workspace, IK, admittance input) and the measured TCP speed within
                           2 % of the configured limit (``settled_at_end`` says separately
                           whether the robot was at rest in the last 0.2 s)
``realtime_factor``        simulated time / wall time of the whole loop (control + plant + log)
``control_step_us_p50`` / ``control_step_us_p99``  the controller's per-cycle time [µs]
                           (:meth:`Pipeline.step`: compensation, filter, predictor, estimator,
                           admittance, tank, limits; the backend's IK/PD/physics are excluded)
"""

from __future__ import annotations

import numpy as np

__all__ = ["METRIC_KEYS", "compute_metrics", "derived_signals"]

METRIC_KEYS = (
    "rms_interaction_force", "peak_interaction_force", "rms_tracking_error", "max_tcp_speed",
    "min_energy_tank", "stable", "realtime_factor", "control_step_us_p50", "control_step_us_p99",
)


def _tracking_error(log) -> np.ndarray:
    """The human's intended hand position minus the object's human end, ``(n, 3)`` [m]."""
    return log["hand_intended"] - log["hand"]


def _tcp_speed(log, dt: float) -> np.ndarray:
    """The measured TCP speed, ``(n,)`` [m/s] (central differences)."""
    p = log["tcp"]
    v = np.gradient(p, dt, axis=0) if len(p) > 2 else np.zeros_like(p)
    return np.linalg.norm(v, axis=1)


def derived_signals(log: dict[str, np.ndarray], dt: float | None = None) -> dict:
    """Per-sample signals the metrics are computed from, for the entries the log has:
    ``tracking_error`` (the distance intended hand - actual hand [m]) and ``tcp_speed``
    [m/s]; ``dt`` defaults to the median step of ``t``."""
    t = log["t"]
    if dt is None:
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.002
    out = {}
    if "hand_intended" in log and "hand" in log:
        out["tracking_error"] = np.linalg.norm(_tracking_error(log), axis=1)
    if "tcp" in log:
        out["tcp_speed"] = _tcp_speed(log, dt)
    return out


def compute_metrics(log: dict[str, np.ndarray], *, wall_time: float, fault: str,
                    v_limit: float, dt: float) -> dict:
    """Metrics of a run from its per-cycle log (see the module docstring for the keys)."""
    t = log["t"]
    n = len(t)
    fh = log["human_force"]
    err = _tracking_error(log)
    p = log["tcp"]
    speed = _tcp_speed(log, dt)
    us = log["ctrl_us"]
    finite = all(np.all(np.isfinite(a)) for k, a in log.items() if k not in ("tank", "x_hat"))
    # "at rest at the end": the last 0.2 s of TCP speed below 2 cm/s
    tail = speed[-max(1, int(0.2 / dt)):]
    settled = bool(np.all(tail < 0.02))
    out = {
        "rms_interaction_force": float(np.sqrt(np.mean(np.sum(fh * fh, axis=1)))) if n else 0.0,
        "peak_interaction_force": float(np.max(np.linalg.norm(fh, axis=1))) if n else 0.0,
        "rms_tracking_error": float(np.sqrt(np.mean(np.sum(err * err, axis=1)))) if n else 0.0,
        "max_tcp_speed": float(np.max(speed)) if n else 0.0,
        "min_energy_tank": (float(np.nanmin(log["tank"])) if n and np.any(np.isfinite(log["tank"]))
                            else None),
        "stable": bool(finite and not fault and (n == 0 or np.max(speed) <= 1.02 * v_limit)),
        "realtime_factor": float((n * dt) / wall_time) if wall_time > 0 else float("inf"),
        "control_step_us_p50": float(np.percentile(us, 50)) if n else 0.0,
        "control_step_us_p99": float(np.percentile(us, 99)) if n else 0.0,
        **({"control_step_cpu_us_p50": float(np.percentile(log["ctrl_cpu_us"], 50)),
            "control_step_cpu_us_p99": float(np.percentile(log["ctrl_cpu_us"], 99))}
           if n and "ctrl_cpu_us" in log else {}),
        # context (not part of the fixed key set, but useful in every run folder)
        "fault": fault,
        "settled_at_end": settled,
        "tcp_speed_limit": v_limit,
        "tcp_speed_within_limit": bool(np.max(speed) <= v_limit * 1.02) if n else True,
        "peak_tracking_error": float(np.max(np.linalg.norm(err, axis=1))) if n else 0.0,
        "rms_compliant_vs_tcp": float(np.sqrt(np.mean(np.sum((log["p_c"] - p) ** 2, axis=1))))
        if n else 0.0,
        "speed_limited_fraction": float(np.mean(log["speed_limited"])) if n else 0.0,
        "simulated_time": float(n * dt),
        "wall_time": float(wall_time),
        "cycles": int(n),
    }
    return out
