"""cocarry tune: Optuna's seeded TPE against a (tiny) population beats the defaults, and the same
seed gives the same trials."""

from __future__ import annotations

import json

import pytest

from cocarry.errors import CocarryError
from cocarry.system import load_scenario
from cocarry.system.study import study_from_dict

pytest.importorskip("optuna")

# fast-lateral's admittance (M 2 kg, D 40 here) on two humans, 0.8 s each; the damping range's upper
# part is heavy, its lower part light: the tuner must find the light end
TINY = {
    "base": "fast-lateral", "n": 2, "seed": 3, "duration": 0.8,
    "set": {"admittance.damping": 40.0},
    "vary": {"human.stiffness": {"loguniform": [200.0, 1000.0]}},
    "tune": {"metric": "rms_interaction_force", "statistic": "median", "trials": 20,
             "params": {"admittance.mass": {"loguniform": [0.8, 6.0]},
                        "admittance.damping": {"uniform": [5.0, 60.0]},
                        "predictor.name": {"choice": ["none", "hold"]}},
             "constraints": {"failure_rate": 0.0, "p95.peak_interaction_force": 60.0}},
}


def test_tune_beats_the_defaults_and_is_reproducible(tmp_path):
    from cocarry.system.tune import tune

    spec = study_from_dict(json.loads(json.dumps(TINY)), source="tiny")
    a = tune(spec, tmp_path / "a", params=["admittance.mass", "admittance.damping"],
             workers=1, progress=False)
    assert a["best_feasible"] and len(a["trials"]) == 20
    assert a["best"]["objective"] < 0.9 * a["defaults"]["objective"]
    assert set(a["best"]["values"]) == {"admittance.mass", "admittance.damping"}
    best = load_scenario(tmp_path / "a" / "best.toml")
    assert best["admittance"]["damping"] == [a["best"]["values"]["admittance.damping"]] * 3
    assert best["admittance"]["mass"] == [a["best"]["values"]["admittance.mass"]] * 3
    assert best.duration == 0.8 and (tmp_path / "a" / "optuna.db").exists()
    # the same seed proposes the same trials (10 random start-up trials, then TPE's)
    b = tune(spec, tmp_path / "b", params=["admittance.mass", "admittance.damping"],
             trials=12, workers=1, progress=False)
    assert [t["values"] for t in b["trials"]] == [t["values"] for t in a["trials"][:12]]
    assert [t["objective"] for t in b["trials"]] == [t["objective"] for t in a["trials"][:12]]
    # the SQLite study resumes: one more trial, the first 12 kept
    c = tune(spec, tmp_path / "b", params=["admittance.mass", "admittance.damping"],
             trials=13, workers=1, progress=False)
    assert len(c["trials"]) == 13 and c["trials"][:12] == b["trials"]


def test_tune_spec_errors_name_the_problem(tmp_path):
    from cocarry.system.tune import parse_tune

    spec = study_from_dict(json.loads(json.dumps(TINY)), source="tiny")
    with pytest.raises(CocarryError, match="'admittance.mas' has no range"):
        parse_tune(spec, ["admittance.mas"])
    for change, word in (({"metric": "comfort"}, "unknown metric 'comfort'"),
                         ({"statistic": "mode"}, "statistic"),
                         ({"constraints": {"p99.peak_interaction_force": 1.0}},
                          "unknown constraint"),
                         ({"params": {"admittance.mass": {"uniform": [-1.0, 2.0]}}},
                          "admittance.mass"),
                         ({"params": {}}, "at least one key")):
        raw = json.loads(json.dumps(TINY))
        raw["tune"].update(change)
        with pytest.raises(CocarryError, match=word):
            parse_tune(study_from_dict(raw, source="tiny"))
