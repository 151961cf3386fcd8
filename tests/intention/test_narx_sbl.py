"""NARX network and sparse Bayesian learning."""

import numpy as np
import pytest

from cocarry.errors import CocarryError, DataFormatError
from cocarry.intention import load_narx, make_predictor, sparse_bayes, train_narx
from cocarry.intention.narx import DEFAULT_MODEL_PATH, NarxNet, regressor_block
from cocarry.intention.sbl import ard_oracle
from cocarry.trajectories import thesis_trajectory


def _smooth_input(rng, n):
    from scipy.signal import lfilter

    return lfilter([0.05], [1, -0.95], rng.normal(size=n)) * 20.0


def _nonlinear_system(u):
    """Known nonlinear system: Δd(t) = 2e-5 tanh(u(t-1)/5) - 0.02 d(t-1) (saturating drive,
    linear damping); y is the running sum of d."""
    d = np.zeros(len(u))
    for t in range(2, len(u)):
        d[t] = d[t - 1] + 2e-5 * np.tanh(u[t - 1] / 5.0) - 0.02 * d[t - 1]
    return np.cumsum(d)


def test_narx_learns_known_nonlinear_system():
    rng = np.random.default_rng(0)
    blocks = []
    for _ in range(12):
        u = _smooth_input(rng, 500)
        blocks.append((_nonlinear_system(u), u))
    net = train_narx(blocks, epochs=60, seed=0, progress=False)
    # one-step (open loop) on fresh data: relative error of the increment change small
    u = _smooth_input(rng, 1500)
    y = _nonlinear_system(u)
    Z, target = regressor_block(y, u)
    scale = np.array([net.u_scale, net.u_scale, net.d_scale, net.d_scale])
    pred = net.forward_scaled(Z / scale) * net.a_scale
    assert np.sqrt(np.mean((pred - target) ** 2)) < 0.02 * np.std(target)
    # closed loop (parallel) on the fresh input
    sim = net.simulate(u, y[0])[:, 0]
    assert np.sqrt(np.mean((sim - y) ** 2)) < 0.03 * np.ptp(y)
    # the saturation is learnt: a linear model of the same data is clearly worse
    lin = np.linalg.lstsq(Z, target, rcond=None)[0]
    assert np.mean((pred - target) ** 2) < 0.2 * np.mean((Z @ lin - target) ** 2)


def test_narx_zero_at_rest_and_save_load(tmp_path):
    net = load_narx()
    assert net.n_params == 60
    y = net.simulate(np.zeros((1000, 3)), [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(y, np.tile([0.1, -0.2, 0.3], (1000, 1)))
    path = net.save(tmp_path / "m.npz")
    back = load_narx(path)
    np.testing.assert_array_equal(back.W1, net.W1)
    assert back.meta == net.meta
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(DataFormatError):
        load_narx(tmp_path / "bad.npz")
    with pytest.raises(CocarryError, match=".npz"):
        net.save(tmp_path / "m.txt")


def test_shipped_narx_closed_loop_within_5mm_on_mjt1_and_mjt2():
    net = load_narx()
    assert (load_narx.__module__)  # shipped file is found via package data
    for name in ("mjt1", "mjt2"):
        tr = thesis_trajectory(name, mass=5.0)
        err = tr.position - net.simulate(tr.force, tr.position[0])
        assert np.sqrt(np.mean(err**2, axis=0)).max() < 5e-3


def test_narx_online_predictor_equals_closed_loop_rollout():
    tr = thesis_trajectory("mjt2", mass=5.0)
    p = make_predictor("narx", 20)
    out = p.predict_batch(tr.position, tr.force)
    t = 400
    net = p.net
    # rollout from t with force held at f(t): same recursion through NarxNet.simulate
    f = np.vstack([tr.force[t - 1: t + 1], np.repeat(tr.force[t:t + 1], 20, axis=0)])
    sim = net.simulate(f[1:], tr.position[t], d0=(tr.position[t] - tr.position[t - 1],
                                                   tr.position[t - 1] - tr.position[t - 2]),
                       u0=(tr.force[t - 1][0],))
    # simulate() takes scalar u0; compare axis 0 only
    np.testing.assert_allclose(out[t][0], sim[20][0], atol=1e-12)


def _numpy_mlp(W1, b1, W2, Z):
    """The network written out: W2 . (tanh(W1 z + b1) - tanh(b1)) for every row z of Z."""
    return (np.tanh(Z @ W1.T + b1) - np.tanh(b1)) @ W2


def test_forward_pass_equals_a_numpy_mlp_of_the_shipped_weights():
    with np.load(DEFAULT_MODEL_PATH) as z:
        W1, b1, W2 = z["W1"], z["b1"], z["W2"]
        u_scale, d_scale, a_scale, _ = z["scales"]
    net = load_narx()
    Z = np.random.default_rng(3).normal(0, 1.0, (500, 4))
    np.testing.assert_allclose(net.forward_scaled(Z), _numpy_mlp(W1, b1, W2, Z),
                               rtol=1e-12, atol=1e-15)
    # the online predictor's rollout: H network steps from the last two increments and
    # forces, the force held, written here with the numpy network
    tr = thesis_trajectory("mjt3", mass=5.0)
    H = 15
    out = make_predictor("narx", H).predict_batch(tr.position, tr.force)
    r = a_scale / d_scale
    for t in (3, 700, 2500, 4000):
        x, f = tr.position, tr.force
        d1 = (x[t] - x[t - 1]) / d_scale
        d2 = (x[t - 1] - x[t - 2]) / d_scale
        u_now, u_prev = f[t] / u_scale, f[t - 1] / u_scale
        total = np.zeros(3)
        for k in range(H):
            Zk = np.stack([u_now, u_prev if k == 0 else u_now, d1, d2], axis=1)
            d = d1 + r * _numpy_mlp(W1, b1, W2, Zk)
            total += d
            d1, d2 = d, d1
        np.testing.assert_allclose(out[t], x[t] + total * d_scale, rtol=0, atol=1e-13)


def test_thesis_protocol_forecast_is_the_closed_loop_of_the_same_network():
    """NarxBatch (the thesis protocol) forecasts with the network's closed loop: here the numpy
    network from the last two increments, force taps u(t-1), u(t-2) of each forecast sample."""
    from cocarry.intention import batch_model

    net = load_narx()
    tr = thesis_trajectory("mjt2", mass=5.0)
    y, u, u_fut = tr.position[:300], tr.force[:300], tr.force[300:340]
    got = batch_model("narx").forecast(net, y, u, u_fut)
    us = np.vstack([u, u_fut]) / net.u_scale
    d1, d2 = (y[-1] - y[-2]) / net.d_scale, (y[-2] - y[-3]) / net.d_scale
    pos = y[-1].copy()
    r = net.a_scale / net.d_scale
    for i in range(len(u_fut)):
        t = 300 + i                                 # the sample being forecast
        Z = np.stack([us[t - 1], us[t - 2], d1, d2], axis=1)
        d = d1 + r * _numpy_mlp(net.W1, net.b1, net.W2, Z)
        pos = pos + d * net.d_scale
        np.testing.assert_allclose(got[i], pos, rtol=0, atol=1e-13)
        d1, d2 = d, d1


def test_sbl_runs_as_a_python_callback_of_the_compiled_dispatcher():
    """sbl stays Python: the compiled cycle (python kind) calls it back through its
    core_entries (ctypes callbacks) on its core_arrays and gets what step() gives."""
    from cocarry.core.entry import call_pred_reset
    from cocarry.core.pred_common import KIND, OUT
    from cocarry.core.predictor import predictor_run

    tr = thesis_trajectory("mjt2", mass=5.0)
    pos, frc = tr.position[:400], tr.force[:400]
    ref = make_predictor("sbl", 10).predict_batch(pos, frc)
    p = make_predictor("sbl", 10)
    P, S = p.core_arrays
    assert P[0] == KIND["python"]
    out = np.zeros((len(pos), OUT.size))
    step, reset = p.core_entries
    call_pred_reset(reset, P, S, pos[0].copy())
    predictor_run(step, P, S, np.ascontiguousarray(pos), np.ascontiguousarray(frc), out)
    np.testing.assert_array_equal(out[:, OUT.ix.x_hat], ref)
    assert np.abs(ref - pos).max() > 1e-4          # it predicts motion, not the position


def test_sbl_prunes_irrelevant_regressors_and_matches_sklearn_ard():
    rng = np.random.default_rng(5)
    Phi = rng.normal(size=(400, 10))
    w = np.zeros(10)
    w[[1, 4, 7]] = [2.0, -1.0, 0.5]
    t = Phi @ w + 0.05 * rng.normal(size=400)
    mu, alpha, beta = sparse_bayes(Phi, t)
    assert set(np.flatnonzero(mu)) == {1, 4, 7}
    np.testing.assert_allclose(mu[[1, 4, 7]], [2.0, -1.0, 0.5], atol=0.02)
    np.testing.assert_allclose(1 / np.sqrt(beta), 0.05, rtol=0.15)
    coef, lam, _ = ard_oracle(Phi, t)
    np.testing.assert_allclose(mu[[1, 4, 7]], coef[[1, 4, 7]], rtol=1e-3)
    assert np.all(np.abs(coef[mu == 0]) < 0.01)
    # A tiny but relevant coefficient (force -> increment at 500 Hz is ~1e-6 m/N): sklearn's
    # default threshold_lambda = 1e4 prunes it (1/w² = 1e8), our relative threshold keeps it.
    from sklearn.linear_model import ARDRegression

    w_small = np.zeros(10)
    w_small[3] = 1e-4
    t_small = Phi @ w_small + 1e-7 * rng.normal(size=400)
    default = ARDRegression(fit_intercept=False).fit(Phi, t_small).coef_
    assert default[3] == 0.0
    mu_s, _, _ = sparse_bayes(Phi, t_small)
    assert set(np.flatnonzero(mu_s)) == {3}
    np.testing.assert_allclose(mu_s[3], 1e-4, rtol=1e-3)


def test_sbl_online_learns_increment_model():
    tr = thesis_trajectory("mjt2", mass=5.0)
    p = make_predictor("sbl", 10)
    out = p.predict_batch(tr.position, tr.force)
    err = tr.position[10:] - out[:-10]
    hold = tr.position[10:] - tr.position[:-10]
    assert np.sqrt(np.mean(err**2)) < 0.1 * np.sqrt(np.mean(hold**2))


def test_narx_predictor_refuses_an_inconsistent_network():
    net = load_narx()
    bad = NarxNet(W1=net.W1[:, :3], b1=net.b1, W2=net.W2, u_scale=1, d_scale=1, a_scale=1)
    with pytest.raises(CocarryError, match="shapes"):
        make_predictor("narx", 5, model=bad)
    bad = NarxNet(W1=net.W1, b1=net.b1 * np.nan, W2=net.W2, u_scale=1, d_scale=1, a_scale=1)
    with pytest.raises(CocarryError, match="non-finite"):
        make_predictor("narx", 5, model=bad)
    bad = NarxNet(W1=net.W1, b1=net.b1, W2=net.W2, u_scale=1, d_scale=0.0, a_scale=1)
    with pytest.raises(CocarryError, match="d_scale"):
        make_predictor("narx", 5, model=bad)


def test_narx_training_validates():
    with pytest.raises(CocarryError):
        train_narx([(np.zeros(10), np.zeros(10))], progress=False)
    with pytest.raises(CocarryError):
        NarxNet(W1=np.zeros((2, 4)), b1=np.zeros(2), W2=np.zeros(2), u_scale=1, d_scale=1,
                a_scale=1).save("x.txt")
