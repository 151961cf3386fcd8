"""ARX: coefficient recovery, MATLAB sign convention, thesis protocol, RLS = batch weighted LS;
the core's fit against scipy.linalg.lstsq and its forecasts against numpy recursions written
here."""

import numpy as np
import pytest
import scipy.linalg
from scipy.signal import lfilter

from cocarry.errors import CocarryError
from cocarry.intention import (
    IMPROVED_ARX,
    THESIS_ARX,
    ARXSpec,
    batch_model,
    fit_arx,
    thesis_protocol,
)
from cocarry.intention.arx import ArxOnline, WindowedARX
from cocarry.trajectories import thesis_trajectory


def _numpy_regressors(w, u, na, nb, nk):
    """Rows t = start..n-1 of [-w(t-1..t-na), u(t-nk..t-nk-nb+1)] and the targets w(t)."""
    start = max(na, nk + nb - 1)
    rows = np.arange(start, len(w))
    cols = [-w[rows - i] for i in range(1, na + 1)] + [u[rows - nk - j] for j in range(nb)]
    return np.column_stack(cols), w[rows]


def _reference_fit(y, u, spec):
    """The ARX least squares by scipy/numpy: differenced output, gelsy (qr) or unit-RMS scaled
    lstsq (svd), the integrators multiplied back into A(q)."""
    w, uw = y, u
    for _ in range(spec.integrators):
        w, uw = np.diff(w), uw[1:]
    X, t = _numpy_regressors(w, uw, spec.na, spec.nb, spec.nk)
    if spec.solver == "qr":
        theta = scipy.linalg.lstsq(X, t, lapack_driver="gelsy")[0]
    else:
        scale = np.sqrt(np.mean(X**2, axis=0))
        used = scale > 0
        theta = np.zeros(X.shape[1])
        sol = np.linalg.lstsq(X[:, used] / scale[used], t, rcond=spec.rcond)[0]
        theta[used] = sol / scale[used]
    poly = np.r_[1.0, theta[:spec.na]]
    for _ in range(spec.integrators):
        poly = np.convolve(poly, [1.0, -1.0])
    return poly[1:], theta[spec.na:]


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


@pytest.mark.parametrize("coupled", [False, True])
def test_rls_equals_batch_weighted_least_squares(coupled):
    """Exponentially-weighted RLS from P0 = p0 I is the weighted least squares
    (sum_t lam^(m-t) phi phi^T + lam^m / p0 I) theta = sum_t lam^(m-t) phi d over its m
    updates: built here from the scaled increments and forces, with numpy. (Sample 0 carries
    no information, zero regressor and target, and is skipped by the dead zone.)"""
    rng = np.random.default_rng(4)
    n, lam, p0 = 1500, 0.998, 1e3
    f = rng.normal(size=(n, 3)) * 5.0
    d = np.zeros((n, 3))
    for t in range(2, n):   # d(t) = 0.6 d(t-1) + 1e-4 f(t-1) - 2e-5 f(t-2) + bias + noise
        d[t] = 0.6 * d[t - 1] + 1e-4 * f[t - 1] - 2e-5 * f[t - 2] + 3e-6 + 1e-6 * rng.normal(size=3)
    x = np.cumsum(d, axis=0)
    p = ArxOnline(1, 0.002, na=1, nb=2, nk=1, bias=True, lam=lam, p0=p0, p_max=1e12,
                  dead_zone=0.0, coupled=coupled)
    p.predict_batch(x, f)
    ds, fs = p.d_scale, p.f_scale
    inc = np.vstack([np.zeros((1, 3)), np.diff(x, axis=0)]) / ds       # d(0) = 0: x(-1) = x(0)
    fsc = f / fs
    for ax in range(3):
        rows = []
        for t in range(1, n):
            d1 = inc[t - 1, ax]
            taps = [fsc[t - 1 - j] if t - 1 - j >= 0 else np.zeros(3) for j in range(2)]
            force = np.concatenate(taps) if coupled else np.array([tp[ax] for tp in taps])
            rows.append(np.concatenate([[d1], force, [1.0]]))
        Phi = np.array(rows)
        m = n - 1
        wts = lam ** (m - 1 - np.arange(m))
        A = (Phi * wts[:, None]).T @ Phi + lam**m / p0 * np.eye(Phi.shape[1])
        theta = np.linalg.solve(A, (Phi * wts[:, None]).T @ inc[1:, ax])
        np.testing.assert_allclose(p.theta[ax], theta, rtol=1e-6, atol=1e-9)
    if not coupled:
        np.testing.assert_allclose(p.coefficients["b"][0], [1e-4, -2e-5], rtol=2e-2)
        np.testing.assert_allclose(p.coefficients["a"][:, 0], -0.6, atol=5e-3)


@pytest.mark.parametrize("na, nb, nk, coupled", [(2, 2, 1, False), (1, 3, 0, False),
                                                 (0, 2, 2, False), (2, 2, 1, True)])
def test_rls_forecast_is_the_model_iterated_with_the_force_held(na, nb, nk, coupled):
    """The prediction is x + d_scale * sum of the next H increments of the fitted model with
    the future force held at f(t): here by scipy's lfilter on the input term (the forecast the
    core's recursion replaced) from the model's own coefficients."""
    rng = np.random.default_rng(8)
    n, H = 400, 25
    f = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    x = np.cumsum(np.cumsum(f, axis=0), axis=0) * 1e-7
    p = ArxOnline(H, 0.002, na=na, nb=nb, nk=nk, coupled=coupled, max_speed=1e3, guard=False)
    out = p.predict_batch(x, f)
    th = p.theta
    inc = np.diff(x, axis=0) / p.d_scale
    fsc = f / p.f_scale
    t = n - 1
    for ax in range(3):
        g = np.full(H, th[ax, -1])                           # bias
        for j in range(nb):
            for k in range(1, H + 1):
                idx = t + k - nk - j
                fv = fsc[min(idx, t)]                        # the future force is held
                g[k - 1] += (th[ax, na + 3 * j: na + 3 * j + 3] @ fv if coupled
                             else th[ax, na + j] * fv[ax])
        a = th[ax, :na]
        past = inc[::-1, ax][:na]                            # d(t), d(t-1), ...
        zi = np.array([sum(a[i] * past[i - k] for i in range(k, na)) for k in range(na)])
        dk = lfilter([1.0], np.r_[1.0, -a], g, zi=zi)[0] if na else g
        expected = x[t, ax] + dk.sum() * p.d_scale
        assert out[t, ax] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_rls_no_windup_when_motion_stops():
    tr = thesis_trajectory("mjt2", mass=5.0)
    pos = np.vstack([tr.position, np.repeat(tr.position[-1:], 20000, axis=0)])
    frc = np.vstack([tr.force, np.zeros((20000, 3))])
    p = ArxOnline(50, 0.002)
    out = p.predict_batch(pos, frc)
    assert np.all(np.einsum("aii->a", p.P) <= p.p_max * p.n_par * (1 + 1e-9))
    np.testing.assert_allclose(out[-1], pos[-1], atol=1e-9)  # at rest: predicts rest


@pytest.mark.parametrize("solver", ["qr", "svd"])
def test_fit_is_scale_invariant_up_to_huge_finite_data(solver):
    """A diverged thesis-protocol forecast feeds the refit huge finite values: the least
    squares still solves them (scaling y and u together leaves the coefficients unchanged);
    only non-finite data fail."""
    rng = np.random.default_rng(1)
    u = rng.normal(size=400)
    y = _simulate([-1.5, 0.7], [0.5, 0.25], 1, u)
    spec = ARXSpec(na=2, nb=2, nk=1, solver=solver)
    ref = fit_arx(y, u, spec)
    scale = 1e306 if solver == "qr" else 1e150     # (svd: the column RMS squares the data)
    big = fit_arx(scale * y, scale * u, spec)      # qr: sum(|y|) overflows, the data do not
    np.testing.assert_allclose(big.a, ref.a, rtol=1e-9)
    np.testing.assert_allclose(big.b, ref.b, rtol=1e-9)
    with pytest.raises(CocarryError, match="finite"):
        fit_arx(np.r_[y[:-1], np.inf], u, spec)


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


def _windowed_run(spec=None, n=700, H=50, **kw):
    rng = np.random.default_rng(4)
    t = np.arange(n) * 0.002
    x = np.stack([0.2 * np.sin(1.3 * t), 0.1 * np.cos(0.7 * t), 0.05 * t], axis=1)
    f = 30 * np.gradient(x, axis=0) / 0.002 + rng.normal(0, 0.3, x.shape)
    x = x + rng.normal(0, 1e-5, x.shape)
    p = WindowedARX(H, 0.002, **({"spec": spec} if spec is not None else {}), guard=False, **kw)
    out = p.predict_batch(x, f)
    return p, out, x, f


@pytest.mark.parametrize("spec", [THESIS_ARX, IMPROVED_ARX, ARXSpec(na=2, nb=2, nk=0,
                                                                      integrators=2,
                                                                      solver="svd")])
def test_windowed_refit_equals_scipy_least_squares(spec):
    """The model the predictor holds is the least squares of its window solved by scipy (gelsy)
    or numpy (scaled lstsq) on regressors built here."""
    p, _, _, _ = _windowed_run(spec, n=700, refit=1, stable_only=False)
    y, u = p.window_samples()
    assert len(y) == p.window
    for i, mdl in enumerate(p.models):
        a, b = _reference_fit(y[:, i], u[:, i], spec)
        np.testing.assert_allclose(mdl.a, a, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(mdl.b, b, rtol=1e-9, atol=1e-15)
        ref = fit_arx(y[:, i], u[:, i], spec)            # the offline fit is the same fit
        np.testing.assert_array_equal(ref.a, mdl.a)
        np.testing.assert_array_equal(ref.b, mdl.b)


def test_fit_arx_equals_scipy_lstsq_on_a_long_record():
    tr = thesis_trajectory("mjt4", mass=5.0)
    rng = np.random.default_rng(2)
    y = tr.position[:, 0] + rng.normal(0, 1e-5, tr.n_samples)
    for spec in (THESIS_ARX, IMPROVED_ARX):
        m = fit_arx(y, tr.force[:, 0], spec)
        a, b = _reference_fit(y, tr.force[:, 0], spec)
        np.testing.assert_allclose(m.a, a, rtol=1e-7, atol=1e-10)
        np.testing.assert_allclose(m.b, b, rtol=1e-7, atol=1e-14)


@pytest.mark.parametrize("na,nb,nk,integ", [(5, 1, 1, 0), (2, 2, 1, 0), (0, 2, 1, 0),
                                            (3, 2, 0, 0), (1, 3, 0, 1)])
def test_windowed_forecast_equals_a_numpy_recursion(na, nb, nk, integ):
    """The per-refit forecast map applied to the window gives the H-step recursion of the
    model with the force held, run here in numpy."""
    spec = ARXSpec(na=na, nb=nb, nk=nk, integrators=integ, solver="svd" if integ else "qr")
    H = 30
    p, out, x, f = _windowed_run(spec, H=H, stable_only=False)
    t = len(x) - 1
    for i, mdl in enumerate(p.models):
        a, b = mdl.a, mdl.b
        y = list(x[: t + 1, i])
        u = list(f[: t + 1, i]) + [f[t, i]] * H
        for k in range(t + 1, t + 1 + H):
            y.append(-sum(a[j] * y[k - 1 - j] for j in range(len(a)))
                     + sum(b[j] * u[k - nk - j] for j in range(nb)))
        assert out[t, i] == pytest.approx(y[-1], rel=1e-9, abs=1e-11)
        # the model's own MATLAB-style forecast (the core's recursion) agrees too
        fc = mdl.forecast(x[: t + 1, i], f[: t + 1, i], np.full(H, f[t, i]))
        assert fc[-1] == pytest.approx(y[-1], rel=1e-9, abs=1e-11)


def test_windowed_stability_guard_and_the_faithful_arx_thesis():
    """stable_only keeps the previous model when a refit has a root beyond 2^(1/H); the
    arx-thesis default is unguarded."""
    from cocarry.intention import make_predictor

    assert make_predictor("arx-thesis", 10).stable_only is False
    rng = np.random.default_rng(0)
    n = 300
    x = np.zeros((n, 3))
    x[:, 0] = np.cumsum(np.cumsum(rng.normal(size=n))) * 1e-4 * 1.02 ** np.arange(n)
    f = rng.normal(size=(n, 3))
    p = WindowedARX(50, 0.002, spec=ARXSpec(na=2, nb=1, nk=1), window=40, refit=1)
    events = []
    for k in range(n):
        p.step(x[k], f[k])
        events.append(p.refit_event)
        if p.models is not None:
            roots = np.abs(np.roots(np.r_[1.0, p.models[0].a]))
            assert roots.max() < 2.0 ** (1 / 50)
    assert "unstable" in events and "accepted" in events
    with pytest.raises(CocarryError, match="window"):
        WindowedARX(10, window=5)
    with pytest.raises(CocarryError, match="stagger"):
        WindowedARX(10, refit=2, stagger=True)
    with pytest.raises(CocarryError, match="spec"):
        WindowedARX(10, spec="thesis")
