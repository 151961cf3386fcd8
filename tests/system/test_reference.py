"""The compiled loop reproduces the reference logs recorded with the last Python implementation
(commit d7b9d1e, ``tests/data/reference/record.py``), and every shipped scenario keeps its limits.

Tolerances (TCP position, compliant position, forces; every 10th cycle as recorded):

* 1e-9 m / 1e-7 N for the scenarios whose computation did not change (measured: ~1e-14); the
  two with the minjerk predictor with its fit within the refit cycle (``spread = false``) as
  recorded — the default spreads it over six cycles (3 mm, 3 %: tested below);
* thesis-ch6: 1e-6 m / 1e-3 N (measured 1.8e-8 m): its ARX predictor refits by least squares
  every 20 samples, and a least-squares solution moves by up to cond(X) · eps relative (cond ≤
  4e8 on its windows, ``tests/intention/test_reference_replays.py``) when anything before it
  rounds otherwise (a few sums of the loop are associated differently); the closed loop feeds
  those differences back;
* fast-lateral: the admittance's command is now limited with a 5 % speed margin (issue 12: the
  reference's measured TCP speed overshot the limit to 0.410 m/s); with the margin set to 0 it
  reproduces the reference to 1e-9 m, with the default it keeps the measured speed below 0.4 m/s;
* thesis-ch6-literal is the thesis's literal design, which runs into a limit cycle (the loop is
  chaotic: a 1e-15 change grows to centimetres); it is checked qualitatively: the same limit
  cycle in both, agreeing until it has grown.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cocarry.system import builtin_names, builtin_scenario, run_scenario

REF = Path(__file__).resolve().parents[1] / "data" / "reference" / "scenarios.npz"
EVERY = 10
EXACT = ["push-and-stop", "massless-object", "long-light", "human-stiffens", "noisy-lift",
         "stiffening-online"]
# metrics that do not depend on the wall clock or on the engine's name
METRICS = ["rms_interaction_force", "peak_interaction_force", "rms_tracking_error",
           "max_tcp_speed", "min_energy_tank", "peak_tracking_error", "rms_compliant_vs_tcp",
           "speed_limited_fraction", "cycles", "ik_failures", "torque_saturated_steps"]


@cache
def reference():
    return np.load(REF)


SPREAD = {"human-stiffens", "stiffening-online"}      # minjerk: its fit spread over cycles


@cache
def run(name: str, margin: float | None = None, spread: bool = True):
    scen = builtin_scenario(name)
    if margin is not None:
        scen = scen.replace(limits={"speed_margin": margin})
    if not spread:
        scen = scen.replace(predictor={"settings": {"spread": False}})
    return run_scenario(scen)


def _ref(name, key):
    return reference()[f"{name}/{key}"]


def _ref_metrics(name):
    return json.loads(str(reference()[f"{name}/metrics"]))


def _max_dev(res, name, key):
    a = np.asarray(res.log[key])[::EVERY]
    b = _ref(name, key)
    assert a.shape == b.shape, (name, key, a.shape, b.shape)
    return float(np.nanmax(np.abs(a - b)))


def test_the_reference_covers_every_shipped_scenario():
    names = {k.split("/")[0] for k in reference().files} - {"inputs"}
    assert names == set(builtin_names())


@pytest.mark.parametrize("name, pos_tol, force_tol", [(n, 1e-9, 1e-7) for n in EXACT]
                         + [("thesis-ch6", 1e-6, 1e-3)])
def test_the_compiled_loop_reproduces_the_reference(name, pos_tol, force_tol):
    res = run(name, spread=name not in SPREAD)
    for key in ("tcp", "p_c", "p_d", "hand"):
        assert _max_dev(res, name, key) < pos_tol, key
    for key in ("force", "human_force", "torque"):
        assert _max_dev(res, name, key) < force_tol, key
    ref = _ref_metrics(name)
    for key in METRICS:
        assert res.metrics[key] == pytest.approx(ref[key], rel=1e-6, abs=1e-9), key
    assert res.metrics["fault"] == ref["fault"] == ""


@pytest.mark.parametrize("name", sorted(SPREAD))
def test_spreading_the_minjerk_fit_changes_the_run_little(name):
    """Spreading the fit (the default) lets each new movement take over 5 samples (10 ms)
    later; measured: TCP within 2.5 mm of the reference, rms human force +0.7 % / +1.7 %."""
    res, ref = run(name), _ref_metrics(name)
    assert _max_dev(res, name, "tcp") < 0.004
    assert res.metrics["rms_interaction_force"] == pytest.approx(ref["rms_interaction_force"],
                                                                 rel=0.03)
    assert res.metrics["max_tcp_speed"] == pytest.approx(ref["max_tcp_speed"], rel=0.01)


def test_fast_lateral_reproduces_the_reference_without_the_speed_margin():
    res = run("fast-lateral", 0.0)
    assert _max_dev(res, "fast-lateral", "tcp") < 1e-9
    assert _max_dev(res, "fast-lateral", "force") < 1e-7
    assert _ref_metrics("fast-lateral")["max_tcp_speed"] > 0.4      # what issue 12 found


def test_the_thesis_literal_design_is_unstable_in_both():
    res, ref = run("thesis-ch6-literal"), _ref_metrics("thesis-ch6-literal")
    # a limit cycle held by the speed limiter in both: limited nearly all the time, never
    # settled, large forces (the reference's metric "stable" was False only because its measured
    # speed overshot the limit, which the speed margin now prevents)
    for m in (ref, res.metrics):
        assert m["speed_limited_fraction"] > 0.9 and m["settled_at_end"] is False
        assert m["rms_interaction_force"] > 20
    # without the speed margin, the same computation until the chaos has grown the rounding
    # differences (measured: < 1e-12 m until 0.08 s, < 1e-9 m until 0.18 s, 1 mm at 0.48 s)
    same = run("thesis-ch6-literal", 0.0)
    early = _ref("thesis-ch6-literal", "t") < 0.15
    tcp = np.asarray(same.log["tcp"])[::EVERY][early]
    assert np.max(np.abs(tcp - _ref("thesis-ch6-literal", "tcp")[early])) < 1e-9
    # and there, as in the reference, the measured speed overshoots the limit
    assert same.metrics["max_tcp_speed"] > 1.02 * 0.5


@pytest.mark.parametrize("name", builtin_names())
def test_every_shipped_scenario_keeps_the_measured_speed_limit_and_runs_without_fault(name):
    res = run(name)
    limit = res.scenario["limits"]["max_tcp_speed"]
    # the measured speed: finite differences of the measured TCP position, every cycle
    speed = np.linalg.norm(np.diff(res.log["tcp"], axis=0), axis=1) / res.scenario.dt
    assert speed.max() <= 1.02 * limit, (speed.max(), limit)
    assert res.metrics["fault"] == ""


def test_the_fast_lateral_move_saturates_the_limit():
    res = run("fast-lateral")
    speed = np.linalg.norm(np.diff(res.log["tcp"], axis=0), axis=1) / res.scenario.dt
    assert res.metrics["speed_limited_fraction"] > 0.05      # the limiter acted ...
    assert speed.max() > 0.9 * 0.4                            # ... at the limit
