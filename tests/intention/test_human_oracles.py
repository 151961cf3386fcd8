"""human-inverse against the closed-form first-order response; the oracles against the path
itself (and the free-hand one against the arm model's equation of motion)."""

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.intention import make_predictor
from cocarry.trajectories import MinimumJerkTrajectory


def test_human_inverse_is_the_first_order_response_to_the_force():
    """At rest with a constant force from sample 0, K e + D de/dt = f gives
    e(t) = f / K (1 - exp(-K t / D)) exactly at the samples (the force is held over each
    sample); the prediction is x + e + H dt de/dt (the sampled derivative)."""
    K, D, dt, H = np.array([400.0, 200.0, 100.0]), np.array([40.0, 30.0, 50.0]), 0.002, 7
    pred = make_predictor("human-inverse", H, dt, stiffness=K, damping=D)
    x = np.array([0.5, 0.1, 0.3])
    f = np.array([2.0, -1.0, 0.5])
    n = 3000
    out = pred.predict_batch(np.tile(x, (n, 1)), np.tile(f, (n, 1)))
    k = np.arange(1, n + 1)[:, None]
    e = f / K * (1 - np.exp(-K * k * dt / D))
    e_prev = f / K * (1 - np.exp(-K * (k - 1) * dt / D))
    np.testing.assert_allclose(out, x + e + (e - e_prev) / dt * H * dt, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(pred.e, f / K, rtol=1e-5)       # >= 12 time constants D/K
    # horizon 0: the intended position now
    p0 = make_predictor("human-inverse", 0, dt, stiffness=K, damping=D)
    np.testing.assert_allclose(p0.predict_batch(np.tile(x, (5, 1)), np.tile(f, (5, 1))),
                               x + e[:5], rtol=1e-11, atol=1e-15)


def test_human_inverse_adds_the_inertia_of_the_measured_acceleration():
    """A constant acceleration a with no force: the filtered acceleration tends to a, and the
    lag to m a / K (the inertia the flange force misses)."""
    K, D, m, dt = 400.0, 40.0, 3.0, 0.002
    pred = make_predictor("human-inverse", 1, dt, stiffness=K, damping=D, acc_mass=m)
    t = np.arange(2500) * dt
    a = np.array([0.5, -0.2, 0.0])
    pos = 0.5 * a * t[:, None] ** 2
    pred.predict_batch(pos, np.zeros_like(pos))
    np.testing.assert_allclose(pred.e, m * a / K, rtol=1e-3, atol=1e-12)
    with pytest.raises(CocarryError, match="positive"):
        make_predictor("human-inverse", 1, stiffness=-1.0)
    with pytest.raises(CocarryError, match="acc_mass"):
        make_predictor("human-inverse", 1, acc_mass=-1.0)
    with pytest.raises(CocarryError, match="stiffness and damping"):
        make_predictor("human-inverse", 1, damping=[1.0, 2.0])


def _path_motion(path, dt):
    T = float(path.times[-1])
    tau = np.minimum(np.arange(int(np.ceil(T / dt)) + 1) * dt, T)
    inside = ((tau > 0) & (tau < T))[:, None]
    return (path.evaluate(tau), np.where(inside, path.evaluate(tau, order=1), 0.0),
            np.where(inside, path.evaluate(tau, order=2), 0.0))


def test_oracle_is_the_intended_path():
    dt, H, delay = 0.002, 25, 0.3
    path = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.2, -0.1, 0.05], [0.3, 0.1, 0.0]],
                                 [0.0, 0.8, 1.5])
    pos, vel, acc = _path_motion(path, dt)
    pred = make_predictor("oracle", H, dt, position=pos, velocity=vel, acceleration=acc,
                          start_delay=delay)
    assert pred.reports_rates
    n = int((delay + 2.0) / dt)
    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.1, (n, 3))                        # the prediction is relative to x
    pred.reset()
    for k in range(n):
        out = pred.step(x[k], np.zeros(3))
        tau = k * dt - delay
        now = path.evaluate(np.array([np.clip(tau, 0, 1.5)]))[0]
        ahead = path.evaluate(np.array([np.clip(tau + H * dt, 0, 1.5)]))[0]
        np.testing.assert_allclose(out, x[k] + ahead - now, atol=1e-12)
        moving = 1e-9 < tau < 1.5 - 1e-9
        for order, got in ((1, pred.velocity), (2, pred.acceleration)):
            want = path.evaluate(np.array([tau]), order=order)[0] if moving else np.zeros(3)
            np.testing.assert_allclose(got, want, atol=1e-9)
    with pytest.raises(CocarryError, match="one length"):
        make_predictor("oracle", H, dt, position=pos, velocity=vel[:-1], acceleration=acc)
    with pytest.raises(CocarryError, match="non-finite"):
        make_predictor("oracle", H, dt, position=pos * np.nan, velocity=vel, acceleration=acc)


def test_freehand_oracle_satisfies_the_arm_model_with_zero_force():
    """x_f solves M x'' + D (x' - x_h') + K (x - x_h) = 0 from rest at x_h(0): checked with
    derivatives taken here numerically from the oracle's positions; it lags x_h and ends there."""
    dt, M, D, K = 0.002, np.array([2.0, 1.5, 2.5]), np.array([40.0, 30.0, 45.0]), 400.0
    path = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]], [0.0, 1.2])
    pos, vel, _ = _path_motion(path, dt)
    pred = make_predictor("oracle-freehand", 10, dt, position=pos, velocity=vel,
                          start_delay=0.1, mass=M, damping=D, stiffness=K)
    tab = pred.table
    xf, vf, af = tab[:, :3], tab[:, 3:6], tab[:, 6:]
    n = len(tab)
    assert n == len(pos) + int(np.ceil(2.0 / dt))
    xh = np.vstack([pos, np.repeat(pos[-1:], n - len(pos), axis=0)])
    vh = np.vstack([vel, np.zeros((n - len(pos), 3))])
    v_num = np.gradient(xf, dt, axis=0)
    a_num = np.gradient(v_num, dt, axis=0)
    inner = slice(5, n - 5)
    np.testing.assert_allclose(v_num[inner], vf[inner], atol=2e-3 * np.abs(vf).max())
    resid = M * a_num + D * (v_num - vh) + K * (xf - xh)
    scale = np.abs(K * (xf - xh)).max()
    assert np.abs(resid[inner]).max() < 0.05 * scale
    np.testing.assert_allclose(af[inner], a_num[inner], atol=0.03 * np.abs(af).max())
    assert np.abs(xf - xh).max() > 1e-3                 # x_f is not x_h ...
    np.testing.assert_allclose(xf[-1], pos[-1], atol=1e-6)   # ... but ends there
    np.testing.assert_allclose(xf[0], pos[0], atol=1e-15)
