"""The simulated human arm is the ground truth: check it against closed forms."""

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.human import HumanArm, ParameterChange, simulate_interaction, task_intention
from cocarry.impedance import Probe
from cocarry.trajectories import SensorNoise


def _path(n=500, dt=0.002, seed=0):
    t = np.arange(n) * dt
    rng = np.random.default_rng(seed)
    w = rng.uniform(1, 10, 3) * 2 * np.pi
    x = 0.01 * np.sin(np.outer(t, w))
    v = 0.01 * w * np.cos(np.outer(t, w))
    a = -0.01 * w**2 * np.sin(np.outer(t, w))
    return t, x, v, a


def test_three_parameter_force_is_the_model_diagonal_and_full():
    t, x, v, a = _path()
    xh = np.array([0.1, -0.2, 0.05])
    arm = HumanArm([1.0, 1.5, 2.0], [10, 20, 30], [100, 500, 900], intention=xh)
    f = arm.forces(t, x, v, a)
    want = np.array([100, 500, 900]) * (xh - x) + np.array([10, 20, 30]) * (0 - v) \
        - np.array([1.0, 1.5, 2.0]) * a
    np.testing.assert_allclose(f, want, rtol=1e-12, atol=1e-12)
    K = np.array([[500, 100, 0], [100, 400, 50], [0, 50, 300.0]])
    armf = HumanArm(1.0, 20.0, K, intention=xh)
    f = armf.forces(t, x, v, a)
    np.testing.assert_allclose(f, (xh - x) @ K.T - 20 * v - a, rtol=1e-12, atol=1e-12)
    # the step-by-step call gives the same numbers
    armf.reset()
    g = np.array([armf.force(tk, x[k], v[k], a[k]) for k, tk in enumerate(t)])
    np.testing.assert_allclose(g, f, rtol=1e-12, atol=1e-12)


def test_intention_trajectory_is_followed():
    intent = task_intention([0, 0, 0], [0.3, 0, 0], 0.5, 1.0, 2.0)
    arm = HumanArm(1.0, 20.0, 400.0, intention=intent)
    xh, vh = arm.intention(1.0)
    np.testing.assert_allclose(xh[0], 0.15, atol=1e-9)   # minimum jerk midpoint
    f = arm.force(1.0, np.zeros(3), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(f[0], 400 * 0.15 + 20 * vh[0], rtol=1e-9)


def test_parameter_step_and_ramp():
    arm = HumanArm(1.0, 20.0, 200.0, changes=[ParameterChange(1.0, stiffness=400.0),
                                             ParameterChange(2.0, damping=40.0, ramp=1.0)])
    assert arm.parameters(0.99)["stiffness"][0, 0] == 200
    assert arm.parameters(1.0)["stiffness"][0, 0] == 400
    assert arm.parameters(2.5)["damping"][1, 1] == pytest.approx(30.0)
    assert arm.parameters(3.5)["damping"][2, 2] == 40
    x = np.full(3, -0.01)
    z = np.zeros(3)
    assert arm.force(0.5, x, z, z)[0] == pytest.approx(2.0)
    assert arm.force(1.5, x, z, z)[0] == pytest.approx(4.0)
    # batch agrees with the step-by-step evaluation across the ramp
    t = np.arange(0, 4, 0.002)
    X = np.tile(x, (len(t), 1))
    V = np.tile(np.array([0.1, 0.1, 0.1]), (len(t), 1))
    fb = arm.forces(t, X, V, np.zeros_like(X))
    arm.reset()
    fs = np.array([arm.force(tk, X[k], V[k], np.zeros(3)) for k, tk in enumerate(t)])
    np.testing.assert_allclose(fb, fs, atol=1e-9)


def test_five_parameter_arm_matches_eq_3_29():
    M, b1, k1, b2, k2 = 1.2, 30.0, 3000.0, 15.0, 400.0
    dt = 0.0005
    arm = HumanArm(M, b2, k2, grip=(k1, b1), dt=dt)
    for freq in (2.0, 8.0):
        w = 2 * np.pi * freq
        t = np.arange(int(6 / dt)) * dt
        x = 0.002 * np.sin(w * t)
        X = np.column_stack([x, x, x])
        V = np.gradient(X, dt, axis=0)
        f = arm.forces(t, X, V, np.zeros_like(X))
        tail = t > 3
        # fit the steady-state sinusoid of the force
        A = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
        c, *_ = np.linalg.lstsq(A, f[tail, 0], rcond=None)
        F = c[0] + 1j * c[1]  # x = Im(X e^{jωt}), f = Im(F e^{jωt})
        s = 1j * w
        H = (M * s**2 + (b1 + b2) * s + k1 + k2) / (
            b1 * M * s**3 + (b1 * b2 + k1 * M) * s**2 + (b2 * k1 + b1 * k2) * s + k1 * k2)
        # force applied to the hand is −f; X/(−F) = H
        np.testing.assert_allclose(0.002 / (-F), H, rtol=0.02)
    # static: series springs
    arm.reset()
    z = np.zeros(3)
    for k in range(20000):
        f = arm.force(k * dt, np.full(3, -0.01), z, z)
    np.testing.assert_allclose(f, 0.01 * k1 * k2 / (k1 + k2), rtol=1e-3)


def test_sensor_noise_level_and_continuous_drift():
    arm = HumanArm(1.0, 20.0, 300.0, noise=SensorNoise(drift_std=0.0, seed=3))
    z = np.zeros(3)
    e = np.array([arm.measure(z) for _ in range(20000)])
    np.testing.assert_allclose(e.std(axis=0), [0.35, 0.22, 0.20], rtol=0.05)
    lag1 = [np.corrcoef(e[1:, j], e[:-1, j])[0, 1] for j in range(3)]
    np.testing.assert_allclose(lag1, 0.2, atol=0.03)
    arm = HumanArm(1.0, 20.0, 300.0, noise=SensorNoise(std=(0, 0, 0), drift_std=0.1, seed=3))
    e = np.array([arm.measure(z) for _ in range(10000)])
    assert np.abs(np.diff(e, axis=0)).max() < 0.1 * np.sqrt(0.002) * 6  # no jumps at blocks
    # random walk: variance grows like drift² t
    assert 0.05 < np.abs(e[-1]).max() < 1.5


def test_simulated_interaction_is_consistent():
    intent = task_intention([0, 0, 0], [0.2, 0.1, 0.0], 0.5, 1.5, 3.0)
    arm = HumanArm(1.5, 25.0, 300.0, intention=intent)
    tr = simulate_interaction(arm, 3.0, probe=Probe())
    x, dt = tr.position, 0.002
    vc = (x[2:] - x[:-2]) / (2 * dt)
    ac = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    # robot (admittance) part is exactly central differences; the probe part is analytic
    # (after the probe's fade-in, whose raised cosine has a jump in its second derivative)
    k = slice(200, None)
    assert np.abs(tr.velocity[1:-1] - vc)[k].max() < 1e-3 * np.abs(vc).max()
    assert np.abs(tr.acceleration[1:-1] - ac)[k].max() < 5e-3 * np.abs(ac).max()
    xh = np.column_stack([tr.extras[f"xh_{a}"] for a in "xyz"])
    ft = np.column_stack([tr.extras[f"f{a}_true"] for a in "xyz"])
    vh = arm.intention.sample(tr.t)[1]
    np.testing.assert_allclose(ft, 300 * (xh - x) + 25 * (vh - tr.velocity)
                               - 1.5 * tr.acceleration, atol=1e-9)
    assert np.linalg.norm(x[-1] - [0.2, 0.1, 0.0]) < 0.02  # the robot followed the human


@pytest.mark.parametrize("kw, msg", [
    ({"mass": float("nan")}, "mass"),
    ({"stiffness": -1.0}, "stiffness"),
    ({"damping": [1.0, 2.0]}, "damping"),
    ({"stiffness": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
    ({"mass": 0.0}, "mass"),
    ({"grip": (0.0, 10.0)}, "grip"),
    ({"dt": 0.0}, "dt"),
    ({"changes": [ParameterChange(float("inf"), stiffness=1.0)]}, "changes"),
])
def test_bad_parameters_are_rejected(kw, msg):
    with pytest.raises(CocarryError, match=msg):
        HumanArm(**kw)


def test_bad_batch_input_is_rejected():
    arm = HumanArm()
    with pytest.raises(CocarryError, match="x"):
        arm.forces(np.arange(5.0), np.full((5, 3), np.nan))
    with pytest.raises(CocarryError, match="increasing"):
        arm.forces(np.zeros(5), np.zeros((5, 3)))
    with pytest.raises(CocarryError, match="3 samples"):
        arm.forces(np.arange(2.0), np.zeros((2, 3)))


def test_intention_from_a_minimum_jerk_trajectory_and_a_callable():
    from cocarry.trajectories import preset

    mj = preset("mjt1")
    arm = HumanArm(1.0, 10.0, 100.0, intention=mj)
    t = 0.5 * mj.duration
    np.testing.assert_allclose(arm.intention(t)[0], mj.evaluate(t, 0), atol=1e-6)
    arm2 = HumanArm(1.0, 10.0, 100.0, intention=lambda t: (np.full(3, t), np.ones(3)))
    np.testing.assert_allclose(arm2.force(2.0, np.zeros(3), np.zeros(3), np.zeros(3)),
                               100 * 2.0 + 10 * 1.0)
