"""Record the ``online`` estimator's outputs on probed, stiffening humans (issue 13 fixtures).

Ran ONCE, at commit 544c6cc (the last commit with the Python-only ``OnlineRLS``), with
``PYTHONPATH=src python tests/impedance/data/record_online.py``; ``online_changes.npz`` next to it
is its output and is not regenerated. ``tests/data/reference/replays.npz`` holds the closed-loop
replay, whose unprobed data never trigger a change; these cases do: a probe, the stiffness
doubling mid-record, and the non-default branches (marginal test, inflation restart, no
change-point refit, no fast bank, no carried mass).

Keys: ``<input>/x``, ``<input>/f`` (``(n, 3)`` inputs, float64), ``<case>/out`` (``(n, 18)``:
mass, damping, stiffness, mass_std, damping_std, stiffness_std after every sample),
``<case>/changes`` (sample indices at which the change counter grew), ``<case>/input`` (its
input's name), ``<case>/settings`` (JSON of the ``make_estimator`` settings).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cocarry.human import HumanArm, ParameterChange, simulate_interaction, task_intention
from cocarry.impedance import Probe, make_estimator
from cocarry.trajectories import SensorNoise

HERE = Path(__file__).resolve().parent

INPUTS = {  # (M, D, K, noise, K after the change at 3 s)
    "soft-clean": (1.2, 12.0, 110.0, False, 220.0),
    "mid-noisy": (1.0, 20.0, 400.0, True, 800.0),
}
CASES = {
    "default-soft": ("soft-clean", {}),
    "default-mid": ("mid-noisy", {}),
    "marginal-inflate": ("mid-noisy", {"test": "marginal", "restart": "inflate"}),
    "no-refit": ("mid-noisy", {"changepoint_window": None}),
    "no-carry-mass": ("soft-clean", {"carry_mass": False, "block": 0.02}),
    "single-bank": ("mid-noisy", {"tau_fast": None, "tau": 1.5}),
}


def simulate(M, D, K, noise, k_after, duration=5.0, seed=0):
    intent = task_intention([0, 0, 0], [0.25, -0.15, 0.1], 0.5, 2.0, duration)
    arm = HumanArm(M, D, K, intention=intent, changes=[ParameterChange(3.0, stiffness=k_after)],
                   noise=SensorNoise(drift_std=0.05, seed=seed) if noise else None)
    probe = Probe(band=(3.0, 10.0), amplitude=0.004, start=0.5, seed=seed)
    tr = simulate_interaction(arm, duration, probe=probe, seed=seed)
    return np.ascontiguousarray(tr.position), np.ascontiguousarray(tr.force)


def main():
    out = {}
    for name, spec in INPUTS.items():
        out[f"{name}/x"], out[f"{name}/f"] = simulate(*spec)
    for case, (inp, settings) in CASES.items():
        x, f = out[f"{inp}/x"], out[f"{inp}/f"]
        est = make_estimator("online", 0.002, **settings)
        rows, changes, seen = [], [], 0
        for k in range(len(x)):
            e = est.step(x[k], f[k])
            rows.append(np.concatenate([e.mass, e.damping, e.stiffness, e.mass_std,
                                        e.damping_std, e.stiffness_std]))
            if est.changes > seen:
                changes.append(k)
                seen = est.changes
        out[f"{case}/out"] = np.array(rows)
        out[f"{case}/changes"] = np.array(changes, int)
        out[f"{case}/input"] = np.array(inp)
        out[f"{case}/settings"] = np.array(json.dumps(settings))
        print(case, "changes at", changes)
    np.savez_compressed(HERE / "online_changes.npz", **out)


if __name__ == "__main__":
    main()
