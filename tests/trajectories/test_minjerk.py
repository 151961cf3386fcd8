import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.trajectories import MinimumJerkTrajectory, flash_hogan, preset, sample_times

RNG = np.random.default_rng(1)


def random_traj(n_wp=4, dims=3, bounds=True):
    wp = RNG.uniform(-1, 1, (n_wp, dims))
    t = np.concatenate([[0.3], 0.3 + np.cumsum(RNG.uniform(0.5, 3, n_wp - 1))])
    kw = {}
    if bounds:
        kw = {k: RNG.uniform(-1, 1, dims) for k in ("v0", "vf", "a0", "af")}
    return MinimumJerkTrajectory(wp, t, **kw), wp, t, kw


def test_boundary_conditions_and_waypoints():
    traj, wp, t, kw = random_traj()
    np.testing.assert_allclose(traj.evaluate(t), wp, atol=1e-12)
    np.testing.assert_allclose(traj.evaluate(t[0], 1), kw["v0"], atol=1e-10)
    np.testing.assert_allclose(traj.evaluate(t[-1], 1), kw["vf"], atol=1e-10)
    np.testing.assert_allclose(traj.evaluate(t[0], 2), kw["a0"], atol=1e-9)
    np.testing.assert_allclose(traj.evaluate(t[-1], 2), kw["af"], atol=1e-9)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_continuity_up_to_snap_at_interior_waypoints(order):
    traj, wp, t, _ = random_traj(n_wp=5)
    for i in range(1, len(t) - 1):
        seg_left = traj.coefficients[i - 1]
        seg_right = traj.coefficients[i]
        h = np.diff(t)
        from math import factorial

        left = sum(factorial(k) / factorial(k - order) * seg_left[k] for k in range(order, 6))
        right = seg_right[order] * factorial(order)
        np.testing.assert_allclose(left / h[i - 1] ** order, right / h[i] ** order,
                                   rtol=1e-9, atol=1e-9)


def test_fifth_derivative_jumps_so_the_test_above_can_fail():
    # The 5th derivative is *not* continuous in general; if it were, the continuity test above
    # could be satisfied by a single global polynomial and would prove nothing.
    traj, wp, t, _ = random_traj(n_wp=4)
    h = np.diff(t)
    left = 120 * traj.coefficients[0][5] / h[0] ** 5
    right = 120 * traj.coefficients[1][5] / h[1] ** 5
    assert np.max(np.abs(left - right)) > 1e-3


def test_two_points_equal_flash_hogan_closed_form():
    x0, xf = np.array([-0.25, 0.0, 0.25]), np.array([0.25, 0.1, 0.4])
    traj = MinimumJerkTrajectory([x0, xf], [0.0, 5.0])
    m = traj.sample(500)
    ref = flash_hogan(x0, xf, 5.0, rate=500)
    for name in ("position", "velocity", "acceleration", "jerk"):
        np.testing.assert_allclose(getattr(m, name), getattr(ref, name), atol=1e-12)
    # thesis eq. 3.4 as printed: x0 + (x0 - xf)(15τ⁴ - 6τ⁵ - 10τ³)
    tau = (m.t / 5.0)[:, None]
    np.testing.assert_allclose(m.position, x0 + (x0 - xf) * (15 * tau**4 - 6 * tau**5
                                                             - 10 * tau**3), atol=1e-12)


def test_derivatives_are_consistent_with_finite_differences():
    traj, *_ = random_traj()
    t = np.linspace(traj.times[0] + 1e-3, traj.times[-1] - 1e-3, 50)
    eps = 1e-6
    for order in range(4):
        num = (traj.evaluate(t + eps, order) - traj.evaluate(t - eps, order)) / (2 * eps)
        np.testing.assert_allclose(num, traj.evaluate(t, order + 1), rtol=1e-5, atol=1e-4)


def test_lower_jerk_cost_than_perturbed_trajectories_with_same_constraints():
    traj, wp, t, kw = random_traj(n_wp=4)
    best = traj.jerk_cost()
    # A perturbation that keeps every constraint: add eta(t) = bump vanishing with its first two
    # derivatives at all waypoints (and C^4 overall), e.g. a sum of (s(1-s))^5 bumps per segment.
    tt = np.linspace(t[0], t[-1], 20001)
    base = traj.evaluate(tt, 0)
    for _trial in range(5):
        amp = RNG.normal(size=(len(t) - 1, wp.shape[1])) * 0.05
        seg = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        s = (tt - t[seg]) / np.diff(t)[seg]
        bump = (s * (1 - s)) ** 5 * 1e3
        pert = base + amp[seg] * bump[:, None]
        dt = tt[1] - tt[0]
        jerk = np.gradient(np.gradient(np.gradient(pert, dt, axis=0), dt, axis=0), dt, axis=0)
        cost = 0.5 * np.sum(jerk[5:-5] ** 2) * dt
        assert cost > best
    # and the numerically integrated cost of the optimum equals the exact one
    jerk = traj.evaluate(tt, 3)
    assert np.isclose(0.5 * np.trapezoid(np.sum(jerk**2, axis=1), tt), best, rtol=1e-4)


def test_any_number_of_dimensions():
    for dims in (1, 2, 6):
        traj, wp, t, _ = random_traj(dims=dims)
        assert traj.sample(100).position.shape[1] == dims
    one_d = MinimumJerkTrajectory([0.0, 1.0, 0.5], [0, 1, 2])
    assert one_d.sample(10).position.shape == (21, 1)


def test_sampling_includes_both_ends():
    t = sample_times(0.0, 5.0, 500)
    assert t.size == 2501 and t[0] == 0.0 and t[-1] == 5.0


@pytest.mark.parametrize(
    "wp, t, kw, match",
    [
        ([[0, 0], [1, 1]], [0, 0], {}, "strictly increasing"),
        ([[0, 0], [1, 1]], [1, 0], {}, "strictly increasing"),
        ([[0, 0]], [0], {}, "at least 2"),
        ([[0, 0], [1, 1]], [0, 1, 2], {}, "one each"),
        ([[0, np.nan], [1, 1]], [0, 1], {}, "non-finite"),
        ([[0, 0], [1, 1]], [0, np.inf], {}, "non-finite"),
        ([[0, 0], [1, 1]], [0, 1], {"v0": [1, 2, 3]}, "v0"),
        ([[0, 0], [1, 1]], [0, 1], {"af": [np.nan, 0]}, "af"),
        ("abc", [0, 1], {}, "waypoints"),
    ],
)
def test_rejects_bad_input(wp, t, kw, match):
    with pytest.raises(CocarryError, match=match):
        MinimumJerkTrajectory(wp, t, **kw)


def test_rejects_times_outside_span_and_bad_rate():
    traj = preset("mjt1")
    with pytest.raises(CocarryError, match="outside"):
        traj.evaluate(5.5)
    with pytest.raises(CocarryError, match="rate"):
        traj.sample(rate=0)
    with pytest.raises(CocarryError, match="unknown trajectory preset"):
        preset("mjt9")


def test_presets_match_table_3_1():
    for name, n_wp, tf in (("mjt1", 2, 5), ("mjt2", 2, 2), ("mjt3", 4, 12), ("mjt4", 3, 13)):
        traj = preset(name)
        assert len(traj.times) == n_wp and traj.times[-1] == tf
        m = traj.sample(500)
        assert m.position.shape == (tf * 500 + 1, 3)
        np.testing.assert_allclose(m.velocity[[0, -1]], 0, atol=1e-12)
        np.testing.assert_allclose(m.acceleration[[0, -1]], 0, atol=1e-12)
    m3 = preset("mjt3").evaluate([4.0, 8.0])
    np.testing.assert_allclose(m3, [[2, 0, 0], [1, np.sqrt(3), 0]], atol=1e-12)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_presets_equal_thesis_matlab_output(mjt_reference_dir, k):
    ref = np.loadtxt(mjt_reference_dir / f"mjt{k}.csv", delimiter=",", skiprows=1)
    m = preset(f"mjt{k}").sample(500)
    n = len(ref)  # the MATLAB script drops the final sample
    assert len(m.t) == n + 1
    np.testing.assert_allclose(m.t[:n], ref[:, 0], atol=1e-12)
    assert np.abs(m.position[:n] - ref[:, 1:4]).max() < 1e-9
    assert np.abs(m.velocity[:n] - ref[:, 4:7]).max() < 1e-9
    assert np.abs(m.acceleration[:n] - ref[:, 7:10]).max() < 1e-9
