"""``direct``, ``mix``, the cv fallback of the model-based predictors, ``--predictions`` and
``--train`` (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.core.pred_common import guard_apply, guard_reset, guard_size
from cocarry.errors import CocarryError
from cocarry.intention import METHODS, DirectModel, fit_direct, load_direct, make_predictor
from cocarry.intention.direct import EXPERTS, default_model_path
from cocarry.trajectories import SensorNoise, Trajectory, read_trajectory, thesis_trajectory

DT = 0.002


def _lagged_force_law(n=3000, lag=5, gain=0.02, seed=0):
    """A known linear force -> motion law: v(k) = gain · f(k − lag) [m/s per N], so that
    x(t + lag) − x(t) = gain · dt · Σ_{i=t−lag+1..t} f(i) exactly: the mean force over the last
    ``lag`` samples times ``lag · gain · dt`` — the H = lag step map is the first force block."""
    rng = np.random.default_rng(seed)
    # a broadband force (every axis its own), so that no feature is nearly a combination of
    # the others (a smooth force makes the velocity blocks almost lagged force blocks)
    f = rng.normal(0.0, 5.0, (n, 3))
    v = np.zeros((n, 3))
    v[lag:] = gain * f[:-lag]
    x = np.cumsum(v, axis=0) * DT + np.array([0.4, -0.1, 0.3])
    return x, f


def fit_features(x, f, edges, zero_force=False):
    from cocarry.intention.direct import _features

    return _features(np.asarray(edges), DT, zero_force, x, f)


def test_direct_recovers_the_h_step_map_of_a_known_linear_law():
    x, f = _lagged_force_law()
    H, gain = 5, 0.02
    edges = [0, 5, 10, 20, 40]
    model = fit_direct([(x, f)], DT, horizons=[H], edges=edges, zero_force=False)
    m = len(edges) - 1
    expected = np.zeros(2 * m)
    expected[m] = H * gain * DT          # the mean force over the last 5 samples
    # compared where the units agree: each feature's contribution at its RMS size
    rms = np.sqrt(np.mean(fit_features(x, f, edges) ** 2, axis=(0, 1)))
    np.testing.assert_allclose(model.coef[0] * rms, expected * rms, atol=2e-3 * expected[m] *
                               rms[m])
    # the online predictor with this model predicts the law's future exactly (after 40 samples)
    pred = make_predictor("direct", H, DT, model=model).predict_batch(x, f)
    err = x[40 + H:] - pred[40:-H]
    assert np.max(np.abs(err)) < 1e-3 * np.max(np.abs(x[H:] - x[:-H]))


def test_direct_fit_equals_an_independent_ridge_on_independently_computed_features():
    """The features are the core's online step; here they are recomputed with numpy and the
    ridge solved by scikit-learn at the ridge strength the fit chose."""
    from sklearn.linear_model import Ridge

    tr = thesis_trajectory("mjt2", mass=5.0)
    x, f = tr.position, SensorNoise(seed=3).apply(tr.force)
    edges, H = [0, 3, 8, 20], 10
    model = fit_direct([(x, f)], DT, horizons=[H], edges=edges)
    n = len(x)
    xp = np.vstack([np.repeat(x[:1], edges[-1], axis=0), x])            # start position before t=0
    fz = f - f[0]
    S = np.vstack([np.zeros((edges[-1] + 1, 3)), np.cumsum(fz, axis=0)])  # S[k + e_m + 1] = Σ_0^k
    cols = []
    for j in range(len(edges) - 1):
        e0, e1 = edges[j], edges[j + 1]
        k = np.arange(n)
        cols.append((xp[k + edges[-1] - e0] - xp[k + edges[-1] - e1]) / ((e1 - e0) * DT))
    for j in range(len(edges) - 1):
        e0, e1 = edges[j], edges[j + 1]
        k = np.arange(n) + edges[-1] + 1
        cols.append((S[k - e0] - S[k - e1]) / (e1 - e0))
    X = np.stack(cols, axis=-1)[: n - H]                     # (n − H, 3, 2m)
    X = X.transpose(1, 0, 2).reshape(-1, X.shape[-1])        # axes stacked: x, y, z
    y = (x[H:] - x[:-H]).T.reshape(-1)
    scale = np.sqrt(np.mean(X**2, axis=0))
    lam = float(model.ridge[0])
    sk = Ridge(alpha=lam * len(y), fit_intercept=False, solver="cholesky").fit(X / scale, y)
    np.testing.assert_allclose(model.coef[0], sk.coef_ / scale, rtol=1e-6, atol=1e-12)


def test_mix_converges_to_the_exact_expert():
    # cv exact: constant-velocity motion (the force is noise the direct model reacts to);
    # 40 s: with the shipped memory of 10 s the training prior fades over tens of seconds
    n, H = 20000, 20
    t = np.arange(n) * DT
    x = np.outer(t, [0.1, -0.05, 0.02]) + [0.5, 0.0, 0.3]
    f = np.random.default_rng(2).normal(0.0, 3.0, (n, 3))
    mp = make_predictor("mix", H, DT)
    pred, w = mp.run(x, f)
    cv = EXPERTS.index("cv")
    assert w[-1, cv] > 0.999
    np.testing.assert_allclose(pred[-100:], x[-100:] + H * (x[1] - x[0]), atol=1e-9)
    # direct exact: the known linear law with a model fitted on another realisation of it
    x2, f2 = _lagged_force_law(seed=5)
    model = fit_direct([_lagged_force_law(seed=6)], DT, horizons=[5], edges=[0, 5, 10, 20, 40],
                       zero_force=False)
    _, w2 = make_predictor("mix", 5, DT, model=model, prior_time=0.0).run(x2, f2)
    assert w2[-1, EXPERTS.index("direct")] > 0.99
    assert np.all(np.abs(w2.sum(axis=1) - 1.0) < 1e-12)


def test_mix_expert_sets_leave_experts_out():
    x, f = _lagged_force_law(n=600)
    model = fit_direct([_lagged_force_law(seed=6)], DT, horizons=[5], edges=[0, 5, 10, 20, 40],
                       zero_force=False)
    runs = {}
    for ex in ("basic", "direct", "all", "cv,cv+direct"):
        mp = make_predictor("mix", 5, DT, model=model, experts=ex)
        runs[ex] = mp.run(x, f)
        w = runs[ex][1]
        out = [i for i, e in enumerate(EXPERTS) if e not in mp.experts]
        assert np.all(w[:, out] == 0.0) and np.all(np.abs(w.sum(axis=1) - 1) < 1e-12), ex
    assert make_predictor("mix", 5, DT, model=model, experts="direct").experts == (
        "hold", "cv", "damped", "direct")
    # the direct expert is exact here: leaving it out costs accuracy
    err = {k: np.sqrt(np.mean((x[45:] - p[40:-5]) ** 2)) for k, (p, _) in runs.items()}
    assert err["direct"] < 0.2 * err["basic"]
    with pytest.raises(CocarryError, match="unknown 'cvv'"):
        make_predictor("mix", 5, DT, model=model, experts="cvv,hold")
    with pytest.raises(CocarryError, match="need a model"):
        make_predictor("mix", 5, DT, model="none", experts="all")


def test_nested_selection_of_mix_uses_the_training_recording_and_its_rule():
    """``select_mix`` (benchmarks/eval_real_prediction.py) on a recording of a force -> motion
    law, where the direct expert helps, picks a set with it, and its choice is the safe
    setting with the lowest mean ratio of its own scores."""
    mod = _eval_module()
    grid = [{"eta": 2.0, "memory": 2.0, "experts": "basic"},
            {"eta": 0.5, "memory": 2.0, "experts": "direct"},
            {"eta": 8.0, "memory": 2.0, "experts": "direct"}]
    # lag 20 samples: the default model's first force block (0.04 s at 500 Hz) is the law
    x, f = _lagged_force_law(n=3000, lag=20, seed=3)
    f[0] = 0.0                  # no offset for zero_force to remove
    setting, scores = mod.select_mix([(x, f)], 1 / DT, horizons=(20,), grid=grid)
    assert setting["experts"] == "direct"
    assert scores[0][0] > 1.2 * min(scores[1][0], scores[2][0])   # without direct: worse
    safe = [i for i, (_, w) in scores.items() if w <= mod.WORST_OK]
    assert setting == grid[min(safe, key=lambda i: scores[i][0])]


def test_mix_weights_wait_for_the_truth():
    """Strictly causal delayed feedback: the weights do not move before the first target
    (sample H) has arrived, and start from the training prior (uniform without one)."""
    x, f = _lagged_force_law(n=300)
    x = x + np.outer(np.arange(300) ** 2, [1e-6, 0, 0])   # moving from the start
    H = 25
    _, w = make_predictor("mix", H, DT, model="none").run(x, f)
    np.testing.assert_array_equal(w[:H], np.tile([1 / 3, 1 / 3, 1 / 3, 0, 0], (H, 1)))
    # the first target (of sample 0's predictions, all x(0): no velocity yet) arrives at H,
    # the first that tells the experts apart at H + 1
    assert np.any(w[H + 1] != w[H])
    _, w = make_predictor("mix", H, DT).run(x, f)
    np.testing.assert_array_equal(w[:H], np.tile(w[0], (H, 1)))
    assert w[0, EXPERTS.index("direct")] > w[0, EXPERTS.index("hold")]


def test_guard_falls_back_to_cv_when_the_model_is_worse_and_follows_a_better_model():
    H, n = 10, 400
    t = np.arange(n + H) * DT
    x = np.stack([np.sin(3 * t), np.cos(2 * t), 0.1 * t], axis=1)
    lam = np.exp(-DT / 0.2)
    for kind in ("perfect", "biased"):
        g = np.zeros(guard_size(H))
        guard_reset(g, x[0])
        outs = []
        for k in range(n):
            xh = x[k + H].copy() if kind == "perfect" else x[k] + 0.05
            cv = x[k] + H * (x[k] - x[max(k - 1, 0)])
            guard_apply(1.0, lam, g, x[k].copy(), xh)
            outs.append((xh.copy(), cv))
        model_out = np.array([o[0] for o in outs])
        cv_out = np.array([o[1] for o in outs])
        # before the first target has arrived (sample H) the output is cv's
        np.testing.assert_array_equal(model_out[:H], cv_out[:H])
        late = slice(3 * H, n)
        if kind == "perfect":
            np.testing.assert_array_equal(model_out[late], x[late.start + H:n + H])
        else:
            np.testing.assert_array_equal(model_out[late], cv_out[late])
    # guard off: the model's output untouched
    g = np.zeros(guard_size(H))
    guard_reset(g, x[0])
    xh = x[0] + 0.05
    guard_apply(0.0, lam, g, x[0].copy(), xh)
    np.testing.assert_array_equal(xh, x[0] + 0.05)


def test_model_file_round_trip_and_bad_models(tmp_path):
    m = load_direct(default_model_path())
    assert m.dt == DT and 50 in m.horizons and np.all(np.isfinite(m.prior))
    p = m.save(tmp_path / "m.npz")
    m2 = load_direct(p)
    np.testing.assert_array_equal(m2.coef, m.coef)
    np.testing.assert_array_equal(m2.prior, m.prior)
    with pytest.raises(CocarryError, match="trained at dt = 0.002"):
        make_predictor("direct", 50, 0.02)
    with pytest.raises(CocarryError, match="no horizon 7"):
        make_predictor("mix", 7, DT)
    (tmp_path / "bad.npz").write_text("not a model")
    with pytest.raises(CocarryError, match="not a direct model file"):
        make_predictor("direct", 50, DT, model=tmp_path / "bad.npz")
    with pytest.raises(CocarryError, match="not found"):
        load_direct(tmp_path / "missing.npz")
    with pytest.raises(CocarryError, match="edges"):
        DirectModel(DT, [1, 2], [5], np.zeros((1, 2)))
    with pytest.raises(CocarryError, match="eta"):
        make_predictor("mix", 50, DT, eta=-1.0)


def _csv(tmp_path, name="in.csv", seed=0, n=None):
    tr = thesis_trajectory("mjt4", mass=5.0)
    k = slice(0, n)
    tr = Trajectory(t=tr.t[k], position=tr.position[k],
                    force=SensorNoise(seed=seed).apply(tr.force)[k])
    return tr.to_csv(tmp_path / name)


@pytest.mark.parametrize("method", METHODS)
def test_predictions_file_has_the_columns_and_is_strictly_causal(tmp_path, method):
    """Perturbing the samples after row k changes no prediction made at rows <= k."""
    n, H, k = 300, 10, 150
    src = _csv(tmp_path, n=n)
    tr = read_trajectory(src)
    pert = Trajectory(t=tr.t, position=tr.position.copy(), force=tr.force.copy())
    pert.position[k + 1:] += np.random.default_rng(1).normal(0, 0.01, (n - k - 1, 3))
    pert.force[k + 1:] += 5.0
    other = pert.to_csv(tmp_path / "pert.csv")
    outs = []
    for i, f in enumerate((src, other)):
        out = tmp_path / f"p{i}.csv"
        assert main(["predict", "--input", str(f), "--method", method, "--horizon", str(H),
                     "--predictions", str(out)]) == 0
        outs.append(out)
    head = outs[0].read_text().splitlines()[0]
    assert head == "sample,target,x,y,z"
    a = np.loadtxt(outs[0], delimiter=",", skiprows=1)
    b = np.loadtxt(outs[1], delimiter=",", skiprows=1)
    assert a.shape == (n, 5)
    np.testing.assert_array_equal(a[:, 0], np.arange(n))
    np.testing.assert_array_equal(a[:, 1], np.arange(n) + H)
    np.testing.assert_array_equal(a[: k + 1], b[: k + 1])
    if method != "hold":
        assert np.any(a[k + 1:, 2:] != b[k + 1:, 2:])
    # the file's predictions are the predictor's own
    ref = make_predictor(method, H, DT).predict_batch(tr.position, tr.force)
    np.testing.assert_allclose(a[:, 2:], ref, rtol=0, atol=1e-8)


def test_predict_train_and_model_options(tmp_path, capsys):
    inp = _csv(tmp_path, "in.csv", seed=0)
    train = [_csv(tmp_path, f"train{i}.csv", seed=i + 1) for i in range(2)]
    model = tmp_path / "model.npz"
    assert main(["train-predictor", "--input", *map(str, train), "--horizons", "10", "50",
                 "--out", str(model)]) == 0
    m = load_direct(model)
    assert m.horizons.tolist() == [10, 50] and m.dt == pytest.approx(DT, rel=1e-9)
    j1, j2, png = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "mix.png"
    assert main(["predict", "--input", str(inp), "--method", "mix", "--horizon", "50",
                 "--model", str(model), "--json", str(j1), "--plot", str(png)]) == 0
    assert png.stat().st_size > 0
    assert main(["predict", "--input", str(inp), "--method", "mix", "--horizon", "50",
                 "--train", *map(str, train), "--json", str(j2)]) == 0
    import json

    r1, r2 = json.loads(j1.read_text()), json.loads(j2.read_text())
    for ax in "xyz":   # --train fits what train-predictor fitted (the horizon set differs only)
        assert r1["axes"][ax]["rmse"] == pytest.approx(r2["axes"][ax]["rmse"], rel=1e-6)


def test_train_with_bad_files_is_a_one_line_error(tmp_path, capsys):
    inp = _csv(tmp_path)
    nof = tmp_path / "noforce.csv"
    tr = read_trajectory(inp)
    Trajectory(t=tr.t, position=tr.position).to_csv(nof)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,6\n0.002,1,2,nan,4,5,6\n")
    slow = tmp_path / "slow.csv"
    Trajectory(t=tr.t * 2, position=tr.position, force=tr.force).to_csv(slow)
    cases = {str(tmp_path / "missing.csv"): "missing.csv", str(nof): "no force",
             str(bad): "bad.csv", str(slow): "sample time"}
    for path, words in cases.items():
        capsys.readouterr()
        code = main(["predict", "--input", str(inp), "--method", "direct", "--horizon", "10",
                     "--train", path])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and words in err, (path, err)
    code = main(["predict", "--input", str(inp), "--method", "cv", "--horizon", "10",
                 "--train", str(inp)])
    assert code == 2 and "only for direct and mix" in capsys.readouterr().err


def _eval_module():
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "eval_real_prediction",
        Path(__file__).resolve().parents[2] / "benchmarks" / "eval_real_prediction.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def loo(request):
    from pathlib import Path

    from cocarry.trajectories import read_trajectory as read

    root = Path(__file__).resolve().parents[3] / "shared" / "data" / "thesis"
    import os

    root = Path(os.environ.get("COCARRY_SHARED", root.parent.parent)) / "data" / "thesis"
    files = [root / f"physical_traj_{k}.csv" for k in (1, 2)]
    if not all(f.exists() for f in files):
        pytest.skip(f"real recordings not found in {root} (set COCARRY_SHARED)")
    mod = _eval_module()
    recs = {f"rec{k}": read(f, "thesis", 50.0) for k, f in zip((1, 2), files, strict=True)}
    chosen = {}
    res = mod.evaluate(recs, 50.0, chosen=chosen)
    return res, chosen, mod


def test_on_the_real_recordings_direct_and_mix_beat_cv_and_nothing_shipped_is_much_worse(loo):
    """Leave-one-out 1 <-> 2 (benchmarks/eval_real_prediction.py): direct and mix beat cv by
    >= 15 % at every H; mix is never worse than cv over any 2 s window by more than 5 %; no
    guarded method exceeds 1.5 × cv (arx-thesis is the thesis' unguarded reproduction and
    hold a baseline). ``mix`` is the nested selection (its settings chosen on the training
    recording alone, one of the grid per test recording)."""
    res, chosen, mod = loo
    assert set(chosen) == {"rec1", "rec2"}
    assert all(g in mod.mix_grid() for g in chosen.values())
    assert ("mix (shipped)", 50, "rec1") in res
    for (m, H, test), (ratio, worst, _) in res.items():
        if m in ("direct", "mix"):
            assert ratio < 0.85, (m, H, test, ratio)
        if m == "mix":
            assert worst <= 1.05, (H, test, worst)
        if m not in ("arx-thesis", "hold"):
            assert ratio <= 1.5, (m, H, test, ratio)


def test_scenarios_select_direct_and_mix_with_a_model_and_the_guard(tmp_path):
    from cocarry.system import builtin_scenario
    from cocarry.system.components import make_predictor_or_none

    scen = builtin_scenario("noisy-lift")        # arx-online
    P = scen["predictor"]

    def guard_of(sc):
        pred = make_predictor_or_none(sc["predictor"]["name"], 50, DT, {}, scenario=sc)
        from cocarry.core.pred_rls import RLS_PARAMS

        return RLS_PARAMS.get(pred.core_arrays[0], "guard")

    assert P["guard"] is False and guard_of(scen) == 0.0        # off in closed loop
    assert guard_of(scen.replace(predictor={"guard": True})) == 1.0
    model = fit_direct([_lagged_force_law(seed=7)], DT, horizons=[50],
                       edges=[0, 5, 10, 20, 40])
    model.save(tmp_path / "models" / "m.npz")
    toml = tmp_path / "s.toml"
    toml.write_text('name = "d"\n[predictor]\nname = "mix"\nhorizon = 50\n'
                    'model = "models/m.npz"\n')
    from cocarry.system import load_scenario

    sc = load_scenario(toml)                   # the model path relative to the scenario
    pred = make_predictor_or_none("mix", 50, DT, {}, scenario=sc)
    np.testing.assert_array_equal(pred.model.coef, model.coef)
    with pytest.raises(CocarryError, match="only for direct and mix"):
        toml.write_text('name = "d"\n[predictor]\nname = "cv"\nmodel = "models/m.npz"\n')
        load_scenario(toml)
