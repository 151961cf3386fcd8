"""Training data for the ``direct`` / ``mix`` predictors from the project's simulated humans.

:func:`simulated_recordings` runs closed-loop scenarios (the human arm model of
:mod:`cocarry.human` carrying the bar with the simulated UR10e, 500 Hz, no predictor, the
default sensor noise) with seeded random minimum-jerk intentions, arm impedances and admittance
dampings, and returns what the predictor sees in the loop: the measured TCP position and the
controller's (compensated, filtered) force, base frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["simulated_recordings"]


def simulated_scenarios(n_runs: int, seed: int = 0) -> list[dict]:
    """The raw scenario tables of :func:`simulated_recordings` (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(n_runs)):
        n_wp = int(rng.integers(2, 5))
        wp = [[0.0, 0.0, 0.0]]
        for _ in range(n_wp - 1):
            wp.append([float(v) for v in rng.uniform([-0.3, -0.3, -0.1], [0.3, 0.3, 0.1])])
        times = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 3.0, n_wp - 1))])
        out.append({
            "name": f"predictor-data {seed}-{k}", "seed": int(seed * 1000 + k),
            "trajectory": {"waypoints": wp, "times": [float(t) for t in times],
                           "start_delay": 0.5, "settle": 1.0},
            "human": {"mass": float(rng.uniform(1.5, 3.0)),
                      "damping": float(rng.uniform(20.0, 60.0)),
                      "stiffness": float(rng.uniform(200.0, 600.0))},
            "admittance": {"damping": float(rng.choice([5.0, 10.0, 20.0]))},
            "limits": {"max_tcp_speed": 1.0, "max_tcp_acc": 5.0},
        })
    return out


def simulated_recordings(n_runs: int, seed: int = 0, log=None):
    """``(recordings, dt, meta)``: ``recordings`` a list of ``(tcp position, force)`` pairs
    ``(n, 3)`` [m], [N] of ``n_runs`` seeded simulations (see the module docstring)."""
    from . import run_scenario, scenario_from_dict

    recs, dt = [], None
    for raw in simulated_scenarios(n_runs, seed):
        res = run_scenario(scenario_from_dict(raw, source=raw["name"]))
        if not res.metrics["stable"]:
            if log:
                log(f"  {raw['name']}: unstable, skipped")
            continue
        recs.append((np.asarray(res.log["tcp"]), np.asarray(res.log["force"])))
        dt = res.scenario.dt
        if log:
            log(f"  {raw['name']}: {len(recs[-1][0])} samples, rms force "
                f"{res.metrics['rms_interaction_force']:.2f} N")
    meta = {"data": "cocarry.system.predictor_data.simulated_recordings", "runs": int(n_runs),
            "seed": int(seed), "used": len(recs)}
    return recs, dt, meta
