"""Record the reference logs the one-implementation core (issue 13) must reproduce.

Ran ONCE, at commit d7b9d1e (the last commit with the Python reference classes and their numba
mirrors), with ``PYTHONPATH=src python tests/data/reference/record.py``; the ``.npz`` files next
to it are its output and are not regenerated (the code it calls no longer exists in that form).
Kept for provenance: it says exactly what was recorded and how.

* ``scenarios.npz``: every shipped scenario (``scenarios/*.toml``) run with
  ``run_scenario(engine="python")``; every logged signal, every 10th cycle (key
  ``<scenario>/<signal>``), plus the metrics (``<scenario>/metrics`` as JSON text).
* ``replays.npz``: each online predictor and estimator driven sample by sample with the same
  inputs (TCP position and compensated force of the thesis-ch6 run, first 2000 cycles), their
  outputs at every sample.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from cocarry.system.builtin import builtin_names, builtin_scenario
from cocarry.system.runner import run_scenario

HERE = Path(__file__).resolve().parent
EVERY = 10


def record_scenarios() -> dict:
    out = {}
    for name in builtin_names():
        scen = builtin_scenario(name)
        res = run_scenario(scen, engine="python")
        for key, arr in res.log.items():
            out[f"{name}/{key}"] = np.asarray(arr)[::EVERY]
        m = {k: v for k, v in res.metrics.items() if not isinstance(v, float) or np.isfinite(v)}
        out[f"{name}/metrics"] = np.array(json.dumps(m))
        print(f"{name}: {res.metrics['cycles']} cycles, fault {res.metrics['fault']!r}",
              file=sys.stderr)
        if name == "thesis-ch6":
            out["inputs/x"] = res.log["tcp"][:2000].copy()
            out["inputs/f"] = res.log["force"][:2000].copy()
    return out


def record_replays(x: np.ndarray, f: np.ndarray) -> dict:
    from cocarry.impedance import make_estimator
    from cocarry.intention import make_predictor
    from cocarry.system.components import make_predictor_or_none

    cases = {
        "arx-thesis": ("arx-thesis", 50, {"stagger": True}),
        "arx-thesis-nostagger": ("arx-thesis", 50, {}),
        "arx": ("arx", 50, {}),
        "arx-online": ("arx-online", 25, {}),
        "narx": ("narx", 10, {}),
        "minjerk": ("minjerk", 50, {}),
        "cv": ("cv", 20, {"window": 5}),
        "hold": ("hold", 10, {}),
    }
    out = {}
    for key, (name, h, settings) in cases.items():
        pred = make_predictor(name, h, 0.002, **settings)
        pred.reset(x[0])
        out[f"pred/{key}"] = np.array([pred.step(x[k], f[k]) for k in range(len(x))])
    for key, settings in {"minjerk-rates": {}, "human-inverse": {"stiffness": 400.0,
                                                                  "damping": 40.0}}.items():
        pred = make_predictor_or_none(key, 50, 0.002, settings)
        pred.reset(x[0])
        rows = []
        for k in range(len(x)):
            xh = pred.step(x[k], f[k])
            v = getattr(pred, "velocity", np.full(3, np.nan))
            a = getattr(pred, "acceleration", np.full(3, np.nan))
            rows.append(np.concatenate([xh, v, a]))
        out[f"pred/{key}"] = np.array(rows)
    est_cases = {
        "variable-damping": ("variable-damping", {"mass": 3.0, "b_c": 0.0, "p_max": 0.02,
                                                  "p_min": -0.02}),
        "online": ("online", {}),
    }
    for key, (name, settings) in est_cases.items():
        est = make_estimator(name, 0.002, **settings)
        est.reset()
        rows = []
        for k in range(len(x)):
            e = est.step(x[k], f[k])
            rows.append(np.concatenate([e.mass, e.damping, e.stiffness]))
        out[f"est/{key}"] = np.array(rows)
    return out


if __name__ == "__main__":
    scen = record_scenarios()
    x, f = scen["inputs/x"], scen["inputs/f"]
    np.savez_compressed(HERE / "scenarios.npz", **scen)
    np.savez_compressed(HERE / "replays.npz", x=x, f=f, **record_replays(x, f))
    print("written", file=sys.stderr)
