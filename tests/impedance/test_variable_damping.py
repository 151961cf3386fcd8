"""Variable damping (eqs. 3.31-3.32, 3.35): exact at its defining points, bounded."""

import numpy as np
import pytest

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


def test_fast_step_equals_the_reference_filter_and_damping_law():
    # step() is hand-written in floats for the 500 Hz loop; it must equal the vectorised
    # reference path (CausalFilter differentiator + damping_law, eq. 3.31) to rounding.
    import numpy as np

    from cocarry.impedance.variable_damping import VariableDamping, critically_damped_stiffness

    rng = np.random.default_rng(5)
    t = np.arange(3000) * 0.002
    x = np.column_stack([0.3 * np.sin(1.3 * t), 0.2 * np.cos(0.7 * t), 0.05 * t]) \
        + rng.normal(0, 1e-4, (t.size, 3))
    fast = VariableDamping(p_max=[0.05, 0.1, 0.02], p_min=[-0.04, -0.1, -0.03], mass=[1, 2, 3])
    ref = VariableDamping(p_max=[0.05, 0.1, 0.02], p_min=[-0.04, -0.1, -0.03], mass=[1, 2, 3])
    for xk in x:
        est = fast.step(xk)
        b = ref.damping(ref._intent(xk))
        np.testing.assert_allclose(fast.intent, ref.intent, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(est.damping, b, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(
            est.stiffness, critically_damped_stiffness(np.maximum(b, 0), ref.mass),
            rtol=1e-12, atol=1e-9)
    assert est.damping.min() >= -20 - 1e-9 and est.damping.max() <= 60 + 1e-9
