"""Population studies (cocarry.system.study): spec validation, sampling, determinism across
workers and Ray, interruption + resume, failed runs as rows, the summary's statistics."""

from __future__ import annotations

import csv
import json
import math
import tomllib

import numpy as np
import pytest
from scipy import stats

from cocarry.errors import CocarryError
from cocarry.system import builtin_scenario, run_scenario
from cocarry.system.study import (
    METRIC_COLUMNS,
    TIMING_COLUMNS,
    read_results,
    run_study,
    study_from_dict,
)
from cocarry.system.study_report import bootstrap_ci

# a short, cheap base: 0.5 m sideways in 1 s, no predictor (1.5 s of simulated time per run)
SMALL = {
    "base": "fast-lateral", "n": 3, "seed": 7, "duration": 1.2,
    "vary": {"human.mass": {"uniform": [0.8, 2.5]},
             "human.stiffness": {"loguniform": [100.0, 2000.0]},
             "object.mass": {"choice": [1.0, 3.0]}},
    "random_path": {"waypoints": [2, 3], "length": [0.1, 0.3], "speed": [0.2, 0.4]},
    "factors": {"controller": {"demo": {}, "light": {"admittance.mass": 1.0}}},
}


def _spec(**changes):
    raw = json.loads(json.dumps(SMALL))
    raw.update(changes)
    return study_from_dict(raw, source="test-study")


def _table(path):
    """results.csv without the timing columns (the only ones that measure the machine)."""
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


# --------------------------------------------------------------------------- the spec
def _toml_spec(tmp_path, text):
    p = tmp_path / "study.toml"
    p.write_text(text)
    from cocarry.system.study import load_study

    return load_study(p)


@pytest.mark.parametrize("body, words", [
    ('[vary]\n"human.mas" = { uniform = [1, 2] }\n', ["'human.mas'", "[human] has no key"]),
    ('[vary]\n"human.mass" = { gaussian = [1, 2] }\n', ["unknown distribution 'gaussian'"]),
    ('[vary]\n"human.mass" = { uniform = [2, 1] }\n', ["human.mass", "low < high"]),
    ('[vary]\n"human.mass" = { loguniform = [0, 1] }\n', ["loguniform", "0 < low"]),
    ('[vary]\n"human.mass" = { uniform = [nan, 1] }\n', ["human.mass", "finite"]),
    ('[vary]\n"human.mass" = { normal = [1, -1] }\n', ["normal", "std > 0"]),
    ('[vary]\n"human.mass" = { uniform = [-1, 2] }\n', ["human.mass", "> 0"]),
    ('[vary]\n"human.mass" = { choice = [] }\n', ["choice", "non-empty"]),
    ('[vary]\n"human.mass" = 3.0\n', ["human.mass", "expected a distribution"]),
    ('[vary]\n"seed" = { uniform = [1, 2] }\n', ["'seed' is set per run"]),
    ('[set]\n"limits.max_speed" = 1.0\n', ["limits.max_speed"]),
    ('[factors.c.a]\n"object.kind" = "sofa"\n', ["factors.c.a", "sofa"]),
    ('[factors]\n"human.mass" = [1.0]\n[vary]\n"human.mass" = { uniform = [1, 2] }\n',
     ["both in [vary]"]),
    ('[random_path]\nspeed = [0.0, 1.0]\n', ["random_path.speed"]),
    ('[random_path]\nwidth = [1, 2]\n', ["unknown key 'width'"]),
    ('colour = 1\n', ["unknown key 'colour'"]),
])
def test_bad_specs_are_one_line_errors_naming_the_problem(tmp_path, body, words):
    with pytest.raises(CocarryError) as e:
        _toml_spec(tmp_path, f'base = "fast-lateral"\nn = 2\n{body}')
    assert "\n" not in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_unknown_base_and_bad_n(tmp_path):
    with pytest.raises(CocarryError, match="unknown scenario 'nowhere'"):
        _toml_spec(tmp_path, 'base = "nowhere"\n')
    with pytest.raises(CocarryError, match="n: expected a positive integer"):
        _toml_spec(tmp_path, 'base = "fast-lateral"\nn = 0\n')


def test_distributions_have_the_stated_laws():
    """4000 samples of each [vary] entry against scipy.stats (KS / chi-square, p > 1e-3)."""
    spec = study_from_dict({
        "base": "fast-lateral", "n": 4000, "seed": 1,
        "vary": {"human.mass": {"uniform": [0.5, 3.0]},
                 "human.stiffness": {"loguniform": [100.0, 2000.0]},
                 "human.damping": {"normal": [40.0, 5.0]},
                 "object.mass": {"choice": [1.0, 3.0, 6.0]}}})
    draws = [spec.sample(s)[1] for s in range(spec.n)]
    col = {k: np.array([d[k] for d in draws]) for k in spec.vary}
    assert stats.kstest(col["human.mass"], stats.uniform(0.5, 2.5).cdf).pvalue > 1e-3
    assert stats.kstest(col["human.stiffness"],
                        stats.loguniform(100.0, 2000.0).cdf).pvalue > 1e-3
    assert stats.kstest(col["human.damping"], stats.norm(40.0, 5.0).cdf).pvalue > 1e-3
    counts = [np.sum(col["object.mass"] == v) for v in (1.0, 3.0, 6.0)]
    assert stats.chisquare(counts).pvalue > 1e-3
    # a wrong law is rejected by the same checks (the test can fail)
    assert stats.kstest(col["human.stiffness"], stats.uniform(100.0, 1900.0).cdf).pvalue < 1e-6


def test_a_sample_does_not_depend_on_n_or_on_the_other_keys():
    a, b = _spec(n=3).tasks(), _spec(n=5).tasks()
    assert [t.overrides for t in a] == [t.overrides for t in b[:len(a)]]
    assert len({t.seed for t in b}) == 5 and len(b) == 10          # 5 samples x 2 levels
    assert a[0].overrides["seed"] == a[1].overrides["seed"]         # levels share the sample
    assert a[1].overrides["admittance.mass"] == 1.0 and "admittance.mass" not in a[0].overrides
    fewer = json.loads(json.dumps(SMALL))
    del fewer["vary"]["object.mass"]
    c = study_from_dict(fewer).tasks()
    for t, u in zip(a, c, strict=False):   # the path and the seed come from their own streams
        assert t.overrides["trajectory.waypoints"] == u.overrides["trajectory.waypoints"]
        assert t.seed == u.seed


def test_random_paths_have_the_drawn_length_and_speed():
    spec = _spec(n=20)
    for s in range(spec.n):
        over, cols, _ = spec.sample(s)
        pts = np.array(over["trajectory.waypoints"])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert np.sum(seg) == pytest.approx(cols["path.length"])
        assert 0.1 <= cols["path.length"] <= 0.3 and 0.2 <= cols["path.speed"] <= 0.4
        assert over["trajectory.times"][-1] == pytest.approx(cols["path.length"]
                                                             / cols["path.speed"])
        assert 2 <= len(pts) <= 3 and np.allclose(pts[0], 0.0)


def test_metric_columns_are_the_number_and_boolean_keys_of_metrics_json():
    m = run_scenario(builtin_scenario("fast-lateral").replace(duration=0.1)).metrics
    keys = {k for k, v in m.items() if isinstance(v, int | float | bool) or v is None}
    keys.discard("fault")
    assert keys == set(METRIC_COLUMNS)
    assert set(TIMING_COLUMNS) <= keys


# --------------------------------------------------------------------------- running
@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """The small study, uninterrupted, on one worker (in this process)."""
    out = tmp_path_factory.mktemp("study") / "one"
    return run_study(_spec(), out, workers=1, progress=False)


def test_same_table_from_1_and_2_workers_and_from_ray(tmp_path, full):
    spec = _spec()
    one = full
    two = run_study(spec, tmp_path / "two", workers=2, progress=False)
    t1, t2 = _table(one.out / "results.csv"), _table(tmp_path / "two" / "results.csv")
    assert [int(r["run"]) for r in t1] == list(range(spec.n_runs)) and t1 == t2
    header = next(csv.reader(open(one.out / "results.csv")))
    assert header[:1 + len(spec.vary)] == ["run", *spec.vary]          # the contract's order
    assert header[1 + len(spec.vary):1 + len(spec.vary) + len(METRIC_COLUMNS)] == \
        list(METRIC_COLUMNS)
    assert one.summary["groups"] == two.summary["groups"]     # no timing metric in there
    # the two levels differ (the factor reaches the run) and each run used its sampled human
    assert t1[0]["rms_interaction_force"] != t1[1]["rms_interaction_force"]
    scen = json.loads((one.out / "study.json").read_text())["base"]
    assert scen["duration"] == 1.2
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_study(spec, tmp_path / "ray", ray=True, progress=False, report=False)
    finally:
        ray.shutdown()
    assert _table(tmp_path / "ray" / "results.csv") == t1


def test_interrupt_and_resume_give_the_uninterrupted_table(tmp_path, monkeypatch, full):
    spec = _spec()
    import cocarry.system.study as st

    real, calls = st.run_task, {"n": 0}

    def interrupted(base, task):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(base, task)

    monkeypatch.setattr(st, "run_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_study(spec, tmp_path / "cut", workers=1, progress=False)
    monkeypatch.setattr(st, "run_task", real)
    path = tmp_path / "cut" / "results.csv"
    assert len(read_results(path)) == 3 and not (tmp_path / "cut" / "summary.json").exists()
    with open(path, "a") as f:          # a row torn by the interruption
        f.write("3,1.5,99")
    with pytest.raises(CocarryError, match="--resume"):
        run_study(spec, tmp_path / "cut", workers=1, progress=False)
    res = run_study(spec, tmp_path / "cut", workers=2, resume=True, progress=False)
    assert res.skipped == 3 and res.ran == spec.n_runs - 3
    assert _table(path) == _table(full.out / "results.csv")
    assert (tmp_path / "cut" / "summary.json").exists()
    other = _spec(seed=8)
    with pytest.raises(CocarryError, match="another definition"):
        run_study(other, tmp_path / "cut", workers=1, resume=True, progress=False)


def test_failing_runs_are_rows_with_their_reason(tmp_path, monkeypatch):
    spec = _spec(n=2, factors={"limit": {"ok": {}, "tiny": {"limits.max_force": 0.2}}})
    import cocarry.system.runner as runner

    orig = runner.run_scenario

    def sometimes_raises(scen, progress=None):
        if scen.seed == spec.tasks()[2].seed and scen["limits"]["max_force"] == 100.0:
            raise RuntimeError("boom")
        return orig(scen, progress)

    monkeypatch.setattr(runner, "run_scenario", sometimes_raises)
    res = run_study(spec, tmp_path / "f", workers=1, progress=False)
    rows = res.rows
    assert [r["failed"] for r in rows] == [False, True, True, True]
    assert rows[2]["reason"] == "RuntimeError: boom" and rows[2]["rms_interaction_force"] is None
    assert "force" in rows[1]["reason"].lower()
    g = res.summary["groups"]
    assert g["all"]["failure_rate"] == 0.75 and g["limit=tiny"]["failure_rate"] == 1.0
    assert g["limit=ok"]["failure_reasons"] == {"RuntimeError: boom": 1}
    assert sum(g["limit=tiny"]["failure_reasons"].values()) == 2


# --------------------------------------------------------------------------- statistics
def test_summary_quantiles_are_numpys_and_the_cis_bracket_them(full):
    res = full
    rows = read_results(full.out / "results.csv")
    for label in ("demo", "light"):
        x = np.array([r["rms_interaction_force"] for r in rows
                      if r["controller"] == label and not r["failed"]])
        m = res.summary["groups"][f"controller={label}"]["metrics"]["rms_interaction_force"]
        q = stats.mstats.mquantiles(x, [0.05, 0.5, 0.95], alphap=1, betap=1)  # = numpy linear
        assert [m["p5"], m["median"], m["p95"]] == pytest.approx(list(q), rel=1e-12)
        assert m["median_ci"][0] <= m["median"] <= m["median_ci"][1]
    pair = res.summary["paired"]["controller: light vs demo"]["relative_change"]
    demo = [r for r in rows if r["controller"] == "demo"]
    light = [r for r in rows if r["controller"] == "light"]
    ch = [b["rms_interaction_force"] / a["rms_interaction_force"] - 1 for a, b in
          zip(demo, light, strict=True) if not a["failed"] and not b["failed"]]
    assert pair["rms_interaction_force"]["median"] == pytest.approx(np.median(ch))
    bp = res.summary["by_parameter"]["human.stiffness"]
    assert bp["edges"][0] == min(r["human.stiffness"] for r in rows)
    assert sum(c["runs"] for c in bp["levels"]["controller=demo"]) == 3
    md = (full.out / "summary.md").read_text()
    assert "| controller=light | 3 |" in md and "controller: light vs demo" in md
    for f in ("distributions.png", "metric_vs_parameters.png", "failure_map.png"):
        assert (full.out / f).stat().st_size > 10_000


def test_bootstrap_ci_covers_the_true_median_about_95_percent_of_the_time():
    rng = np.random.default_rng(3)
    hits = []
    for i in range(120):
        x = rng.normal(0.0, 1.0, 150)
        lo, hi = bootstrap_ci(x, 0.5, seed=i)
        hits.append(lo <= 0.0 <= hi)
        assert lo <= np.median(x) <= hi
    assert 0.85 <= np.mean(hits) <= 1.0
    x = rng.normal(0.0, 1.0, 150)
    assert bootstrap_ci(x, 0.5, 1) == bootstrap_ci(x, 0.5, 1)      # seeded
    assert bootstrap_ci([2.0], 0.5, 1) is None and bootstrap_ci([2.0, 2.0], 0.5, 1) == [2.0, 2.0]
    assert not math.isnan(bootstrap_ci(x, 0.95, 1)[0])


def test_study_cli_runs_and_reports(tmp_path):
    from cocarry.cli import main

    p = tmp_path / "s.toml"
    p.write_text('base = "fast-lateral"\nn = 2\nduration = 0.6\n[vary]\n'
                 '"human.damping" = { uniform = [20.0, 60.0] }\n')
    out = tmp_path / "o"
    assert main(["study", "--spec", str(p), "--out", str(out), "--workers", "1",
                 "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["groups"]["all"]["runs"] == 2
    assert tomllib.loads(p.read_text())["n"] == 2
    assert main(["study", "--spec", str(p), "--out", str(out), "--quiet"]) == 2   # exists
    assert main(["study", "--spec", str(p), "--out", str(out), "--resume", "--quiet"]) == 0
