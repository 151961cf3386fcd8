"""The compiled loop (cocarry.system._engine) against the Python reference loop: same logs, bit
for bit, on the demo, on a scenario without predictor/estimator and on variants that take the
rarer branches (faults, no payload, no filter, deadband, no tank); and the engine choice."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.system import builtin_scenario, run_scenario

_TIMING = {"realtime_factor", "control_step_us_p50", "control_step_us_p99", "wall_time",
           "engine", "engine_reason"}


def _assert_same_run(a, b):
    assert a.metrics["engine"] == "python" and b.metrics["engine"] == "compiled"
    assert list(a.log) == list(b.log)
    for key in a.log:
        if key == "ctrl_us":
            continue
        assert a.log[key].shape == b.log[key].shape, key
        assert np.array_equal(a.log[key], b.log[key], equal_nan=True), key
    for key, val in a.metrics.items():
        if key not in _TIMING:
            assert b.metrics[key] == val, key
    assert np.all(b.log["ctrl_us"] > 0) and np.all(np.isfinite(b.log["ctrl_us"]))


@pytest.mark.parametrize("name", ["thesis-ch6", "push-and-stop"])
def test_compiled_loop_reproduces_the_python_loop_bit_for_bit(name):
    scen = builtin_scenario(name)
    a = run_scenario(scen, engine="python")
    b = run_scenario(scen, engine="compiled")
    _assert_same_run(a, b)
    assert b.metrics["stable"] and len(b.log["t"]) == round(scen.duration / scen.dt)


@pytest.mark.parametrize("changes", [
    # force fault mid-run: the same cycle, the same message
    {"limits": {"max_force": 1.5}},
    # massless object (no payload compensation), no filter, deadband, no tank, no noise
    {"object": {"kind": "massless"}, "sensor": {"filter_cutoff": 0.0, "deadband": 0.3,
                                                "noise": False},
     "tank": {"enabled": False}},
    # variable damping with the thesis' negative lower bound paid by a small tank (fallback)
    {"tank": {"initial": 0.06, "max": 0.5, "min": 0.05}, "admittance": {"damping": 5.0}},
    # TCP speed clamp active
    {"limits": {"max_tcp_speed": 0.12}},
])
def test_compiled_loop_matches_on_rare_branches(changes):
    scen = builtin_scenario("thesis-ch6").replace(duration=2.0, **changes)
    a = run_scenario(scen, engine="python")
    b = run_scenario(scen, engine="compiled")
    _assert_same_run(a, b)


def test_fault_and_speed_branches_were_taken():
    # guards the parametrised test above: its variants do reach the branches they are for
    scen = builtin_scenario("thesis-ch6").replace(duration=2.0)
    b = run_scenario(scen.replace(limits={"max_force": 1.5}), engine="compiled")
    assert b.metrics["fault"].startswith("force ")
    assert "limits.max_force 1.5 N" in b.metrics["fault"]
    assert len(b.log["t"]) < round(2.0 / scen.dt)
    c = run_scenario(scen.replace(limits={"max_tcp_speed": 0.12}), engine="compiled")
    assert np.any(c.log["speed_limited"] == 1.0)
    d = run_scenario(scen.replace(tank={"initial": 0.06, "max": 0.5, "min": 0.05},
                                  admittance={"damping": 5.0}), engine="compiled")
    assert np.min(d.log["adm_damping"]) < 0 and d.metrics["min_energy_tank"] < 0.052


def test_engine_choice():
    scen = builtin_scenario("thesis-ch6").replace(duration=0.1)
    raw = scen.to_dict()
    raw["predictor"] = {"name": "cv", "horizon": 50}
    from cocarry.system.scenario import scenario_from_dict

    other = scenario_from_dict(raw)
    r = run_scenario(other)                     # auto: no compiled mirror -> Python loop
    assert r.metrics["engine"] == "python" and "'cv'" in r.metrics["engine_reason"]
    with pytest.raises(CocarryError, match="engine compiled: predictor 'cv'"):
        run_scenario(other, engine="compiled")
    with pytest.raises(CocarryError, match="engine: expected one of"):
        run_scenario(scen, engine="fast")
    assert run_scenario(scen).metrics["engine"] == "compiled"


def test_auto_falls_back_to_python_when_a_mirror_refuses_at_pack_time(monkeypatch):
    # a part unsupported() let through but a pack_* function refuses: auto runs the Python
    # loop and says why; engine="compiled" raises the refusal
    from cocarry.robot import _sim_kernel

    def refuse(*args, **kwargs):
        raise CocarryError("pack_sim: probe refusal")

    monkeypatch.setattr(_sim_kernel, "pack_sim", refuse)
    scen = builtin_scenario("push-and-stop").replace(duration=0.05)
    r = run_scenario(scen)
    assert r.metrics["engine"] == "python" and "probe refusal" in r.metrics["engine_reason"]
    assert r.metrics["stable"] and len(r.log["t"]) == 25
    with pytest.raises(CocarryError, match="compiled loop: pack_sim: probe refusal"):
        run_scenario(scen, engine="compiled")


def test_compiled_loop_reports_progress():
    calls = []
    run_scenario(builtin_scenario("thesis-ch6").replace(duration=0.5), progress=calls.append,
                 engine="compiled")
    assert len(calls) >= 20 and calls[-1] == 1.0
    assert all(b >= a for a, b in zip(calls, calls[1:], strict=False))


def test_arx_spec_without_a_mirror_runs_in_the_python_loop():
    # arx-thesis with another ARXSpec (settings from the Python API): pack_arx cannot mirror
    # it, so unsupported() must name it and auto must run the Python loop instead of raising
    from cocarry.intention.arx import IMPROVED_ARX, ARXSpec
    from cocarry.system import _engine

    scen = builtin_scenario("thesis-ch6").replace(duration=0.1)
    for spec in (IMPROVED_ARX, ARXSpec(na=5, nb=1, nk=1, solver="svd")):
        other = scen.replace(predictor={"settings": {"spec": spec}})
        assert "spec" in _engine.unsupported(other)
        r = run_scenario(other)
        assert r.metrics["engine"] == "python" and "spec" in r.metrics["engine_reason"]
        with pytest.raises(CocarryError, match="engine compiled: predictor.settings.spec"):
            run_scenario(other, engine="compiled")
    same = scen.replace(predictor={"settings": {"spec": ARXSpec(na=5, nb=1, nk=1)}})
    assert _engine.unsupported(same) is None


@pytest.mark.parametrize("parts", [
    {},                                                         # arx-thesis + variable-damping
    {"predictor": {"name": "none", "settings": {}}},            # variable-damping alone
    {"predictor": {"name": "none", "settings": {}},             # the admittance holds
     "estimator": {"name": "constant", "settings": {}}},
    {"predictor": {"name": "minjerk-rates", "use": "rates", "settings": {}},  # minjerk kernel
     "object": {"compensate_inertia": "predicted"}},
])
def test_non_finite_wrench_raises_or_faults_like_the_python_loop(monkeypatch, parts):
    # a NaN in the measured wrench at cycle 100: the predictor / estimator raise in Pipeline.step
    # (the compiled loop must raise the same CocarryError, before any motion command); without
    # them the admittance holds with a fault (same log, same cycle count)
    from cocarry.system import runner

    build = runner.build_run

    def with_nan(scen):
        model, backend, pipeline, n = build(scen)
        backend._noise = backend._noise.copy()
        backend._noise[100, 0] = np.nan
        return model, backend, pipeline, n

    monkeypatch.setattr(runner, "build_run", with_nan)
    scen = builtin_scenario("thesis-ch6").replace(duration=0.4, **parts)
    try:
        a = run_scenario(scen, engine="python")
    except CocarryError as exc:
        with pytest.raises(CocarryError) as got:
            run_scenario(scen, engine="compiled")
        assert str(got.value) == str(exc) and "finite" in str(exc)
    else:
        b = run_scenario(scen, engine="compiled")
        _assert_same_run(a, b)
        assert len(b.log["t"]) == 101 and b.metrics["fault"].endswith("non-finite wrench")


@pytest.mark.parametrize("settings", [{"b_lb": -1e308}, {"b_ub": 1e308}])
def test_rejected_estimate_raises_the_python_loops_error(settings):
    # variable damping with an absurd bound gives a -inf damping (2 b overflows); the pipeline's
    # set_parameters rejects it: the compiled loop must raise the same CocarryError
    scen = builtin_scenario("thesis-ch6").replace(duration=0.4, estimator={"settings": settings})
    with pytest.raises(CocarryError) as ref:
        run_scenario(scen, engine="python")
    with pytest.raises(CocarryError) as got:
        run_scenario(scen, engine="compiled")
    assert str(got.value) == str(ref.value) and "damping" in str(ref.value)


def test_bit_identical_under_another_openblas_kernel(other_openblas_coretype):
    # the compiled loop calls numpy's own BLAS (dgemv, ddot), so on a machine whose OpenBLAS
    # picks another kernel (other rounding) the two loops still agree (the demo and the
    # assistance (d) configuration, whose minjerk norm is a ddot); OPENBLAS_CORETYPE makes
    # this machine's OpenBLAS use another kernel (no effect with another BLAS)
    import os
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from cocarry.system import builtin_scenario, run_scenario\n"
            "s = builtin_scenario('thesis-ch6').replace(duration=1.5, sensor={'deadband': 0.2})\n"
            "from cocarry.experiments import assistance as A\n"
            f"d = A._scenario('mjt1', 'd', A.BEST_CANDIDATES[{_D_LABEL!r}]).replace(duration=3.0)\n"
            "bad = []\n"
            "for sc in (s, d):\n"
            "    a, b = run_scenario(sc, engine='python'), run_scenario(sc, engine='compiled')\n"
            "    assert b.metrics['engine'] == 'compiled'\n"
            "    bad += [k for k in a.log if k != 'ctrl_us' and not np.array_equal(a.log[k], "
            "b.log[k], equal_nan=True)]\n"
            "print('mismatch', bad)\n")
    env = dict(os.environ, OPENBLAS_CORETYPE=other_openblas_coretype)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split("mismatch", 1)[1].strip() == "[]"


# --- the minimum-jerk predictors (intention/_minjerk_kernel.py) and predicted inertia ---------

_D_LABEL = "cand: as above with D 10 and rot D 1"


def _assistance(preset, label, **changes):
    # the scenario as `cocarry experiment assistance` builds it
    from cocarry.experiments import assistance as A

    tables = {**A.BEST_CANDIDATES, **A.REFERENCES, **A.BOUNDS}.get(label)
    if tables is None:
        tables = A.conditions(preset)[label]
    scen = A._scenario(preset, label, tables)
    return scen.replace(**changes) if changes else scen


def test_assistance_d_is_the_configuration_tested_here():
    # guards the tests below: (d) of the assistance table is minjerk-rates with use = "rates"
    # and the predicted inertia, and runs in the compiled loop
    from cocarry.system import _engine

    scen = _assistance("mjt1", _D_LABEL)
    assert scen["predictor"]["name"] == "minjerk-rates" and scen["predictor"]["use"] == "rates"
    assert scen["object"]["compensate_inertia"] == "predicted" and scen["object"]["mass"] > 0
    assert _engine.unsupported(scen) is None


@pytest.mark.parametrize("preset", ["mjt1", "mjt3"])
def test_assistance_d_runs_bit_for_bit(preset):
    scen = _assistance(preset, _D_LABEL)
    a = run_scenario(scen, engine="python")
    b = run_scenario(scen, engine="compiled")
    _assert_same_run(a, b)
    assert b.metrics["stable"] and len(b.log["t"]) == round(scen.duration / scen.dt)
    # the predictor moved p_d (with its own velocity) and predicted ahead of the TCP
    assert np.ptp(b.log["p_d"], axis=0).max() > 0.05
    assert np.any(b.log["x_hat"] != b.log["tcp"])


@pytest.mark.parametrize("label, changes", [
    # plain minjerk with use = "velocity" (the assistance table's (c) row)
    ("variable damping + minjerk", {"duration": 4.0}),
    # minjerk-rates, rates without predicted inertia, 0.5 s window
    ("cand: minjerk-rates (0.5 s window), M 3 kg, D 10, K 0", {"duration": 4.0}),
    # minjerk-rates used as a velocity predictor, predicted inertia from the low-passed
    # derivative of the predicted velocity, with leak and a clamp on the lead
    (_D_LABEL, {"duration": 4.0, "predictor": {"use": "velocity", "leak": 2.0,
                                               "max_lead": 0.02},
                "sensor": {"filter_cutoff": 20.0}}),
    # arx-thesis with predicted inertia (the velocity branch), variable damping
    ("variable damping + arx-thesis", {"duration": 3.0,
                                       "object": {"compensate_inertia": "predicted"}}),
    # predicted inertia with a massless object: no payload term at all
    (_D_LABEL, {"duration": 2.0, "object": {"kind": "massless"}}),
])
def test_minjerk_and_predicted_inertia_variants_run_bit_for_bit(label, changes):
    scen = _assistance("mjt1", label, **changes)
    a = run_scenario(scen, engine="python")
    b = run_scenario(scen, engine="compiled")
    _assert_same_run(a, b)


def test_plain_minjerk_scenario_file_runs_bit_for_bit():
    # scenarios/human_stiffens.toml (minjerk, use velocity) without its human changes
    from pathlib import Path

    from cocarry.system.scenario import load_scenario

    path = Path(__file__).resolve().parents[2] / "scenarios" / "human_stiffens.toml"
    scen = load_scenario(path).replace(duration=5.0, human={"changes": []})
    assert scen["predictor"]["name"] == "minjerk"
    a = run_scenario(scen, engine="python")
    b = run_scenario(scen, engine="compiled")
    _assert_same_run(a, b)
    assert np.any(b.log["x_hat"] != b.log["tcp"])


@pytest.mark.parametrize("changes, reason", [
    ({"predictor": {"use": "position"}}, "predictor.use = 'position'"),
    ({"object": {"compensate_inertia": "measured"}}, "compensate_inertia = 'measured'"),
    ({"object": {"compensate_inertia": "commanded"}}, "compensate_inertia = 'commanded'"),
    ({"predictor": {"name": "cv", "use": "velocity", "settings": {}}}, "predictor 'cv'"),
])
def test_unmirrored_minjerk_variants_run_in_the_python_loop(changes, reason):
    from cocarry.system import _engine

    scen = _assistance("mjt1", _D_LABEL, duration=0.1, **changes)
    assert reason in _engine.unsupported(scen)
    r = run_scenario(scen)
    assert r.metrics["engine"] == "python" and reason in r.metrics["engine_reason"]
    with pytest.raises(CocarryError, match="engine compiled"):
        run_scenario(scen, engine="compiled")


def test_rates_with_a_predictor_that_has_none_is_refused_in_both_loops():
    from cocarry.system import _engine

    scen = _assistance("mjt1", _D_LABEL, duration=0.1, predictor={"name": "minjerk"})
    assert "'rates' with 'minjerk'" in _engine.unsupported(scen)
    with pytest.raises(CocarryError, match="reports its velocity"):
        run_scenario(scen)
