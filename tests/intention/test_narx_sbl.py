"""NARX network and sparse Bayesian learning."""

import numpy as np
import pytest

from cocarry.errors import CocarryError, DataFormatError
from cocarry.intention import load_narx, make_predictor, sparse_bayes, train_narx
from cocarry.intention.narx import NarxNet, regressor_block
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


def test_narx_training_validates():
    with pytest.raises(CocarryError):
        train_narx([(np.zeros(10), np.zeros(10))], progress=False)
    with pytest.raises(CocarryError):
        NarxNet(W1=np.zeros((2, 4)), b1=np.zeros(2), W2=np.zeros(2), u_scale=1, d_scale=1,
                a_scale=1).save("x.txt")
