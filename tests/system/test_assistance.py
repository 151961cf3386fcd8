"""The assistance experiment's bookkeeping (the runs themselves are `cocarry experiment
assistance`, minutes long): best fixed damping per trajectory, (d) chosen by mean ratio."""

from __future__ import annotations

import pytest

from cocarry.experiments.assistance import PREDICTORS, summarise, table_markdown


def _m(rms, stable=True):
    return {"rms_interaction_force": rms, "peak_interaction_force": 2 * rms,
            "rms_tracking_error": 0.001, "max_tcp_speed": 0.2, "min_energy_tank": 5.0,
            "stable": stable, "fault": ""}


def _res():
    res = {}
    rows = {"mjt1": (1.0, 2.0, 0.5, 0.4), "mjt2": (4.0, 3.0, 1.5, 9.0)}
    for t, (f5, f10, ca, cb) in rows.items():
        res[t] = {"fixed D=5": _m(f5), "fixed D=10": _m(f10), "fixed D=1": _m(0.1, False)}
        for p in PREDICTORS:
            res[t][f"variable damping + {p}"] = _m(5.0)
        res[t]["cand: a"] = _m(ca)
        res[t]["cand: b"] = _m(cb)
    return res


def test_summary_compares_each_trajectory_with_its_own_best_fixed_damping():
    res = _res()
    s = summarise(res)
    pt = s["per_trajectory"]
    assert pt["mjt1"]["best_fixed"] == "fixed D=5"       # the unstable D=1 does not count
    assert pt["mjt2"]["best_fixed"] == "fixed D=10"
    # cand a: ratios 0.5 and 0.5 (mean 0.5); cand b: 0.4 and 3.0 -> a is (d)
    assert s["best_combination"] == "cand: a"
    assert pt["mjt1"]["reduction_vs_best_fixed"] == pytest.approx(0.5)
    assert pt["mjt2"]["reduction_vs_best_fixed"] == pytest.approx(0.5)
    assert pt["mjt1"]["meets_40_percent"] and pt["mjt2"]["meets_40_percent"]
    md = table_markdown(res, s)
    assert "cand: a **(d)**" in md and "| mjt2 | fixed D=10 | -50 % | yes |" in md


def test_an_unstable_candidate_is_never_the_best_combination():
    res = _res()
    res["mjt2"]["cand: a"] = _m(0.01, stable=False)
    s = summarise(res)
    assert s["best_combination"] == "cand: b"
    assert s["candidate_mean_ratio"]["cand: a"] == float("inf")


def test_every_condition_and_ablation_is_a_valid_scenario_and_ground_truth_is_never_a_candidate():
    from cocarry.experiments.assistance import (
        ABLATIONS,
        BEST_CANDIDATES,
        BOUNDS,
        _scenario,
        conditions,
    )

    conds = conditions("mjt1")
    for label, tables in list(conds.items()) + list(ABLATIONS.items()):
        sc = _scenario("mjt1", label, tables)
        truth = sc["predictor"]["name"].startswith("oracle") or \
            sc["predictor"]["name"] == "human-inverse"
        assert not (truth and label.startswith("cand")), label
    assert set(BOUNDS) <= set(conds) and set(BEST_CANDIDATES) <= set(conds)
    assert all(label.startswith("bound") for label in BOUNDS)
    assert any(_scenario("mjt1", k, v)["predictor"]["name"] == "oracle-freehand"
               for k, v in BOUNDS.items())
