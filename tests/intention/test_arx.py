"""ARX: coefficient recovery, MATLAB sign convention, thesis protocol, RLS = batch LS."""

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.intention import ARXSpec, batch_model, fit_arx, thesis_protocol
from cocarry.intention.arx import ArxOnline, _regressors
from cocarry.trajectories import thesis_trajectory


def _simulate(a, b, nk, u, noise=None):
    """y(t) = -a1 y(t-1) - ... + b1 u(t-nk) + ... (MATLAB's A(q) y = B(q) u(t-nk))."""
    y = np.zeros(len(u))
    for t in range(len(u)):
        acc = 0.0 if noise is None else noise[t]
        for i, ai in enumerate(a):
            if t - 1 - i >= 0:
                acc -= ai * y[t - 1 - i]
        for j, bj in enumerate(b):
            if t - nk - j >= 0:
                acc += bj * u[t - nk - j]
        y[t] = acc
    return y


@pytest.mark.parametrize("solver", ["qr", "svd"])
def test_recovers_known_arx_coefficients(solver):
    rng = np.random.default_rng(1)
    u = rng.normal(size=800)
    a, b = [-1.5, 0.7], [0.5, 0.25]
    y = _simulate(a, b, 1, u)
    m = fit_arx(y, u, ARXSpec(na=2, nb=2, nk=1, solver=solver))
    np.testing.assert_allclose(m.a, a, atol=1e-9)
    np.testing.assert_allclose(m.b, b, atol=1e-9)
    # forecast = noise-free recursion of the same equation
    fut = m.forecast(y[:600], u[:600], u[600:])
    np.testing.assert_allclose(fut, y[600:], atol=1e-8)


def test_integrator_structure_is_multiplied_into_a():
    rng = np.random.default_rng(2)
    u = rng.normal(size=600)
    # Δy follows a first-order ARX: (1 - 0.8 q^-1)(1 - q^-1) y = 0.1 u(t-1)
    a_full = np.convolve([1, -0.8], [1, -1])[1:]
    y = _simulate(a_full, [0.1], 1, u)
    m = fit_arx(y, u, ARXSpec(na=1, nb=1, nk=1, integrators=1, solver="svd"))
    np.testing.assert_allclose(m.a, a_full, atol=1e-9)
    np.testing.assert_allclose(m.b, [0.1], atol=1e-10)


def test_noisy_fit_is_consistent_for_white_equation_noise():
    rng = np.random.default_rng(3)
    u = rng.normal(size=20000)
    y = _simulate([-0.6], [1.0], 1, u, noise=0.1 * rng.normal(size=20000))
    m = fit_arx(y, u, ARXSpec(na=1, nb=1, nk=1))
    np.testing.assert_allclose(m.a, [-0.6], atol=0.01)
    np.testing.assert_allclose(m.b, [1.0], atol=0.01)


def test_improved_arx_thesis_protocol_beats_thesis_by_far():
    tr = thesis_trajectory("mjt1", mass=1.0)
    res = thesis_protocol(batch_model("arx"), tr.position, tr.force, 50)
    assert not res["diverged"]
    for ax in "xz":  # thesis Table 3.2: 0.0214 (x), 0.0065 (z) at L = 50
        assert abs(res["stats"][ax]["max_abs_error"]) < 1e-5
    assert res["stats"]["y"]["max_abs_error"] == 0.0  # mjt1 does not move in y
    # no measured position used after the start: feeding garbage positions changes nothing
    pos = tr.position.copy()
    pos[50:] = 123.0
    res2 = thesis_protocol(batch_model("arx"), pos, tr.force, 50)
    np.testing.assert_array_equal(res2["prediction"], res["prediction"])


def test_rls_equals_batch_least_squares_after_convergence():
    rng = np.random.default_rng(4)
    n = 3000
    f = rng.normal(size=(n, 3)) * 5.0
    # increment system d(t) = 0.6 d(t-1) + 1e-4 f(t-1) - 2e-5 f(t-2) + noise, per axis
    d = np.zeros((n, 3))
    for t in range(2, n):
        d[t] = 0.6 * d[t - 1] + 1e-4 * f[t - 1] - 2e-5 * f[t - 2] + 1e-6 * rng.normal(size=3)
    x = np.cumsum(d, axis=0)
    p = ArxOnline(1, 0.002, na=1, nb=2, nk=1, bias=False, lam=1.0, p0=1e8, p_max=1e12,
                  dead_zone=0.0)
    p.predict_batch(x, f)
    coef = p.coefficients
    for ax in range(3):
        # same rows as the recursion: every sample, regressors before the start are zero
        dd = np.concatenate([[0.0, 0.0, 0.0], np.diff(x[:, ax])])
        X, t = _regressors(dd, np.concatenate([[0.0, 0.0], f[:, ax]]), 1, 2, 1)
        theta = np.linalg.lstsq(X, t, rcond=None)[0]  # columns: -d(t-1), f(t-1), f(t-2)
        np.testing.assert_allclose(-coef["a"][ax], -theta[:1], rtol=1e-6)
        np.testing.assert_allclose(coef["b"][ax], theta[1:], rtol=1e-6)
    np.testing.assert_allclose(coef["b"][0], [1e-4, -2e-5], rtol=2e-2)


def test_rls_no_windup_when_motion_stops():
    tr = thesis_trajectory("mjt2", mass=5.0)
    pos = np.vstack([tr.position, np.repeat(tr.position[-1:], 20000, axis=0)])
    frc = np.vstack([tr.force, np.zeros((20000, 3))])
    p = ArxOnline(50, 0.002)
    out = p.predict_batch(pos, frc)
    assert np.all(np.einsum("aii->a", p.P) <= p.p_max * p.n_par * (1 + 1e-9))
    np.testing.assert_allclose(out[-1], pos[-1], atol=1e-9)  # at rest: predicts rest


def test_arx_spec_validation():
    with pytest.raises(CocarryError, match="na"):
        ARXSpec(na=-1)
    with pytest.raises(CocarryError, match="solver"):
        ARXSpec(solver="magic")
    with pytest.raises(CocarryError, match="samples"):
        fit_arx(np.zeros(4), np.zeros(4))


def test_coupled_rls_recovers_a_known_3x3_admittance():
    rng = np.random.default_rng(6)
    n = 1500
    f = rng.normal(size=(n, 3)) * 8.0
    A = np.array([[2.0, 0.5, 0.0], [-0.7, 1.0, 0.3], [0.0, 0.2, 1.5]]) * 1e-4
    d = np.zeros((n, 3))
    d[1:] = f[:-1] @ A.T                       # d(t) = A f(t-1)
    x = np.cumsum(d, axis=0)
    p = ArxOnline(1, 0.002, na=0, nb=1, nk=1, bias=False, lam=1.0, p0=1e8, p_max=1e12,
                  dead_zone=0.0, coupled=True)
    p.predict_batch(x, f)
    np.testing.assert_allclose(p.coefficients["b"][:, 0, :], A, atol=1e-9)


def test_roots_within_matches_companion_eigenvalues():
    """The Schur-Cohn stability test decides like max |np.roots| < radius (away from ties)."""
    from cocarry.intention.arx import roots_within

    rng = np.random.default_rng(11)
    checked = 0
    for n in range(1, 7):
        for _ in range(300):
            a = rng.normal(0, 1.5, n) * rng.choice([0.1, 1.0, 3.0])
            radius = rng.choice([0.5, 1.0, 2.0 ** (1 / 50), 1.5])
            r = np.abs(np.roots(np.r_[1.0, a])).max()
            if abs(r - radius) < 1e-9:
                continue
            assert roots_within(a, radius) == (r < radius), (a, radius, r)
            checked += 1
    assert checked > 1700
    # a near-integrator (the thesis' fits) just inside / outside the guard radius
    lim = 2.0 ** (1 / 50)
    for root, inside in ((lim - 1e-6, True), (lim + 1e-6, False)):
        a = np.poly([root, 0.5, -0.3])[1:]
        assert roots_within(a, lim) is inside
    assert not roots_within([np.nan, 0.1], 1.0)


def _windowed_run(spec=None, n=700, **kw):
    from cocarry.intention.arx import WindowedARX

    rng = np.random.default_rng(4)
    t = np.arange(n) * 0.002
    x = np.stack([0.2 * np.sin(1.3 * t), 0.1 * np.cos(0.7 * t), 0.05 * t], axis=1)
    f = 30 * np.gradient(x, axis=0) / 0.002 + rng.normal(0, 0.3, x.shape)
    p = WindowedARX(50, 0.002, **({"spec": spec} if spec is not None else {}), **kw)
    p.reset(x[0])
    out = np.array([p.step(x[k], f[k]) for k in range(n)])
    return p, out


def test_compiled_refit_equals_scipy_gelsy_bit_for_bit():
    p, _ = _windowed_run()
    m = min(p._n, p.window)
    for i, mdl in enumerate(p._fit_qr(m)):
        ref = fit_arx(p._y[-m:, i], p._u[-m:, i], p.spec)
        assert np.array_equal(mdl.a, ref.a) and np.array_equal(mdl.b, ref.b)


@pytest.mark.parametrize("na,nb,nk", [(5, 1, 1), (2, 2, 1), (0, 2, 1), (3, 2, 0)])
def test_compiled_forecast_equals_the_model_recursion(na, nb, nk):
    """The per-refit forecast map (first row of T^H) applied to the window gives the same
    H-step forecast as ARXModel.forecast with the force held (na = 0 included)."""
    spec = ARXSpec(na=na, nb=nb, nk=nk)
    p, _ = _windowed_run(spec, stable_only=False)
    x_last, f_last = p._y[-1].copy(), p._u[-1].copy()
    pred = p._step(x_last, f_last)     # one more sample (the window now ends with it)
    for i, mdl in enumerate(p._models):
        ref = mdl.forecast(p._y[:, i], p._u[:, i], np.full(p.horizon, p._u[-1, i]))[-1]
        assert pred[i] == pytest.approx(ref, rel=1e-9, abs=1e-12)
