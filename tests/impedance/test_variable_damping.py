"""Variable damping (eqs. 3.31-3.32, 3.35): exact at its defining points, bounded."""

import numpy as np
import pytest
from scipy import signal

from cocarry.errors import CocarryError
from cocarry.impedance import (
    TABLE_3_8,
    VariableDamping,
    critically_damped_stiffness,
    damping_law,
    estimate,
)
from cocarry.trajectories import thesis_trajectory


@pytest.mark.parametrize("b_c", [0.0, 7.5])
def test_defining_points_are_exact(b_c):
    p = dict(TABLE_3_8, b_c=b_c)
    s, lb, ub = p["s"], p["b_lb"], p["b_ub"]
    kw = dict(b_ub=ub, b_lb=lb, b_c=b_c, s=s, p_max=0.3, p_min=-0.2)
    assert damping_law(0.0, **kw) == pytest.approx(b_c, abs=1e-12)
    assert damping_law(0.3, **kw) == pytest.approx(s * lb + b_c, abs=1e-12)
    assert damping_law(-0.2, **kw) == pytest.approx(s * ub + b_c, abs=1e-12)


def test_bounded_for_any_input_and_monotone():
    p = np.concatenate([-np.logspace(-12, 300, 400), [0.0], np.logspace(-12, 300, 400)])
    b = damping_law(p, p_max=0.1, p_min=-0.1)
    assert np.all(np.isfinite(b))
    assert b.min() >= -20.0 and b.max() <= 60.0
    assert b.min() == pytest.approx(-20.0) and b.max() == pytest.approx(60.0)
    order = np.argsort(p)
    assert np.all(np.diff(b[order]) <= 1e-12)   # more intent → less damping


def test_critically_damped_stiffness_gives_zeta_one():
    d, m = np.array([13.4164, 40.0]), np.array([3.0, 2.0])
    k = critically_damped_stiffness(d, m)
    np.testing.assert_allclose(d / (2 * np.sqrt(m * k)), 1.0)      # eq. 4.5
    np.testing.assert_allclose(k[0], 15.0, rtol=1e-4)                  # thesis eq. 4.6
    with pytest.raises(CocarryError):
        critically_damped_stiffness(1.0, 0.0)
    # negative damping: no stiffness gives ζ = 1 (d²/4m would be ζ = −1, an unstable pole)
    with pytest.raises(CocarryError, match="energy tank"):
        critically_damped_stiffness(-20.0, 1.0)
    assert critically_damped_stiffness(0.0, 1.0) == 0.0


def test_variable_damping_stiffness_is_never_that_of_negative_damping():
    vd = VariableDamping()
    b = vd.damping(np.array([10.0, 0.0, -10.0]))       # strong acceleration on x: b ≈ −20
    assert b[0] < -19
    vd.reset()
    t = np.arange(400) * 0.002
    x = (0.5 * (t / t[-1]) ** 3)[:, None] * np.ones(3)   # accelerating: p = ẋẍ > 0
    ests = [vd.step(xk) for xk in x]
    d = np.array([e.damping for e in ests])
    k = np.array([e.stiffness for e in ests])
    assert d.min() < 0                                   # the law does go negative here
    np.testing.assert_allclose(k, np.maximum(d, 0) ** 2 / 4.0)
    assert np.all(k[d < 0] == 0)


def test_online_object_on_a_thesis_trajectory():
    tr = thesis_trajectory("mjt4")
    vd = VariableDamping()
    assert np.all(vd.damping_lower_bound == -20.0)
    track = vd.run(tr, calibrate=True)
    b = track.damping
    assert b.min() >= -20 and b.max() <= 60
    # accelerating phases get lower damping than decelerating ones
    intent = tr.velocity * tr.acceleration
    moving = np.abs(intent) > 0.2 * np.abs(intent).max()
    assert np.mean(b[moving & (intent > 0)]) < 0 < np.mean(b[moving & (intent < 0)])
    np.testing.assert_allclose(track.stiffness, np.maximum(b, 0) ** 2 / 4.0)   # eq. 3.35, b ≥ 0
    assert track.info["damping_lower_bound"] == [-20.0] * 3
    assert estimate(tr, "variable-damping").final.mass.tolist() == [1.0] * 3


@pytest.mark.parametrize("kw", [{"b_lb": 5.0}, {"b_ub": -1.0}, {"s": 1.0}, {"s": 0.0},
                                {"p_max": -0.1}, {"p_min": 0.1}, {"mass": 0.0},
                                {"b_c": float("nan")}, {"dt": 0.5}, {"b_c": -100.0},
                                {"b_ub": 0.0}, {"b_lb": 0.0}, {"mass": -1.0}])
def test_impossible_parameters_are_rejected(kw):
    with pytest.raises(CocarryError):
        VariableDamping(**kw)


def _thesis_reference(x, dt, s, b_ub, b_lb, b_c, p_max, p_min, mass, cutoff=10.0):
    """Eqs. 3.31, 3.32 (corrected signs) and 3.35 in plain numpy, the filter by scipy: the
    causal 2nd-order Butterworth started at the first sample's steady state, backward
    differences, p = ẋẍ."""
    sos = signal.butter(2, cutoff, "lowpass", fs=1 / dt, output="sos")
    xf = signal.sosfilt(sos, x, axis=0, zi=signal.sosfilt_zi(sos)[:, :, None] * x[0])[0]
    v = np.diff(xf, axis=0, prepend=x[:1]) / dt
    a = np.diff(v, axis=0, prepend=np.zeros((1, 3))) / dt
    p = v * a
    k_p = np.log((1 + s) / (1 - s)) / np.asarray(p_max)        # eq. 3.32, signs corrected
    k_n = np.log((1 - s) / (1 + s)) / np.asarray(p_min)
    with np.errstate(over="ignore"):
        b = np.where(p >= 0, -b_lb + 2 * b_lb / (1 + np.exp(-k_p * p)) + b_c,      # eq. 3.31
                     b_ub - 2 * b_ub / (1 + np.exp(-k_n * p)) + b_c)
    k = np.maximum(b, 0) ** 2 / (4 * np.asarray(mass))                          # eq. 3.35
    return p, b, k


@pytest.mark.parametrize("settings", [
    {},
    {"p_max": [0.05, 0.1, 0.02], "p_min": [-0.04, -0.1, -0.03], "mass": [1, 2, 3], "b_c": 5.0,
     "cutoff": 6.0, "s": 0.9, "b_ub": 45.0, "b_lb": -10.0},
])
def test_step_run_and_intent_follow_the_thesis_equations(settings):
    """The compiled step, ``run`` and ``user_intent`` against eqs. 3.31/3.35 in numpy with
    scipy's filter. Tolerance 1e-9 of the damping range: the same filter recursion in another
    summation order differs by ~1e-16 m, which the two divisions by dt = 2 ms amplify to
    ~1e-11 in p (measured: damping within 3e-14 N·s/m)."""
    from cocarry.impedance import user_intent
    from cocarry.trajectories import Trajectory

    rng = np.random.default_rng(5)
    dt = 0.002
    t = np.arange(3000) * dt
    x = np.column_stack([0.3 * np.sin(1.3 * t), 0.2 * np.cos(0.7 * t), 0.05 * t]) \
        + rng.normal(0, 1e-4, (t.size, 3))
    law = dict(TABLE_3_8, p_max=0.1, p_min=-0.1, mass=1.0)
    law.update({k: v for k, v in settings.items() if k != "cutoff"})
    p, b, k = _thesis_reference(x, dt, **law, cutoff=settings.get("cutoff", 10.0))
    assert b.min() < 0 < b.max()                       # both branches of eq. 3.31 are exercised
    vd = VariableDamping(dt, **settings)
    tol = 1e-9 * (law["b_ub"] - law["b_lb"])
    intents = []
    for j, xk in enumerate(x):
        e = vd.step(xk)
        intents.append(vd.intent)
        np.testing.assert_allclose(e.damping, b[j], rtol=0, atol=tol)
        np.testing.assert_allclose(e.stiffness, k[j], rtol=1e-9, atol=tol)
        np.testing.assert_array_equal(e.mass, np.broadcast_to(law["mass"], (3,)))
        assert e.mass_std is None and e.stiffness_std is None
    np.testing.assert_allclose(intents, p, rtol=1e-9, atol=1e-9 * np.abs(p).max())
    track = vd.run(Trajectory(t=t, position=x))
    np.testing.assert_allclose(track.damping, b, rtol=0, atol=tol)
    np.testing.assert_allclose(track.stiffness, k, rtol=1e-9, atol=tol)
    np.testing.assert_allclose(track.final.damping, b[-1], rtol=0, atol=tol)
    ui = user_intent(Trajectory(t=t, position=x), cutoff=settings.get("cutoff", 10.0))
    np.testing.assert_allclose(ui, p, rtol=1e-9, atol=1e-9 * np.abs(p).max())
    # the batch law is the step's law
    np.testing.assert_allclose(vd.damping(p), b, rtol=0, atol=tol)


def test_run_and_calibrate_refuse_another_sample_time():
    from cocarry.trajectories import Trajectory

    t = np.arange(100) * 0.004
    tr = Trajectory(t=t, position=np.zeros((100, 3)))
    for call in (VariableDamping(0.002).run, VariableDamping(0.002).calibrate):
        with pytest.raises(CocarryError, match="sample time"):
            call(tr)


@pytest.mark.parametrize("x", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0], [[0, 0, 0]]])
def test_step_rejects_bad_samples(x):
    vd = VariableDamping()
    with pytest.raises(CocarryError, match="finite|shape"):
        vd.step(x)
    with pytest.raises(CocarryError, match="finite|shape"):
        vd.step(np.zeros(3), x)


@pytest.mark.parametrize("kw", [{"p_max": [0.1, 0.2]}, {"p_min": np.full((2, 3), -0.1)},
                                {"p_max": "a"}, {"cutoff": 300.0}, {"mass": [1.0, 2.0]},
                                {"b_ub": "x"}])
def test_bad_ranges_and_shapes_are_rejected(kw):
    with pytest.raises(CocarryError):
        VariableDamping(**kw)


def test_calibrate_takes_a_sampled_minimum_jerk_motion_and_a_forceless_estimate_says_why():
    # a SampledMotion (preset(...).sample) has positions but no force attribute: calibrate needs
    # positions only and used to raise a bare AttributeError; estimation needs the force
    from cocarry.errors import CocarryError
    from cocarry.impedance import make_estimator
    from cocarry.impedance.base import check_xf
    from cocarry.trajectories import preset

    motion = preset("mjt1").sample(500)
    vd = make_estimator("variable-damping", 0.002)
    before = vd.p_max.copy()
    p_max, p_min = vd.calibrate(motion)
    assert np.all(p_max[[0, 2]] > 0) and np.all(p_min < 0)
    assert not np.allclose(p_max[[0, 2]], before[[0, 2]])   # set from the motion (x and z move)
    with pytest.raises(CocarryError, match="has no force"):
        check_xf(motion)
