"""minjerk / minjerk-rates: against the closed-form minimum-jerk profile, the thesis' MATLAB
minimum-jerk trajectories (``../shared``), and the grid fit written in numpy."""

from pathlib import Path

import numpy as np
import pytest

from cocarry.core import pred_minjerk as core
from cocarry.errors import CocarryError
from cocarry.intention import make_predictor, online_protocol
from cocarry.intention.minjerk import minjerk_profile
from cocarry.trajectories import MinimumJerkTrajectory

MJT = Path(__file__).resolve().parents[3] / "shared" / "data" / "thesis" / "mjt_reference"


def _closed_form(t, T, delta):
    """Position, velocity, acceleration of x = delta (10 s^3 - 15 s^4 + 6 s^5), s = t / T."""
    s = np.clip(t / T, 0.0, 1.0)[:, None]
    inside = ((t > 0) & (t < T))[:, None]
    pos = delta * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = np.where(inside, delta * (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
    acc = np.where(inside, delta * (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
    return pos, vel, acc


def test_profile_is_the_closed_form():
    tau = np.linspace(-0.5, 1.5, 401)
    s = np.clip(tau, 0, 1)
    np.testing.assert_allclose(minjerk_profile(tau), 10 * s**3 - 15 * s**4 + 6 * s**5,
                               rtol=0, atol=1e-14)
    assert minjerk_profile(0.5) == 0.5 and minjerk_profile(2.0) == 1.0


@pytest.mark.parametrize("T, delta", [(1.0, [0.3, -0.1, 0.0]), (2.5, [-0.2, 0.05, 0.4])])
def test_rates_and_prediction_follow_the_closed_form_movement(T, delta):
    """On an exact minimum-jerk movement: the reported rates are the closed-form derivatives of
    the fitted movement (exactly), the fit is the movement (to the grid search's accuracy), the
    prediction is the position H samples ahead, and everything stops with the movement."""
    dt, H, refit = 0.002, 50, 10
    delta = np.array(delta)
    t = np.arange(int((T + 0.6) / dt)) * dt
    pos, vel, acc = _closed_form(t, T, delta)
    pos = pos + np.array([0.4, -0.2, 0.9])
    pred = make_predictor("minjerk-rates", H, dt, refit=refit, guard=False)
    pred.reset(pos[0])
    got, fits = [], []
    for k in range(len(t)):
        xh = pred.step(pos[k], np.zeros(3))
        got.append(np.concatenate([xh, pred.velocity, pred.acceleration]))
        fits.append(pred.fit)
    got = np.array(got)
    amp = np.linalg.norm(delta)
    checked = 0
    for k, fit in enumerate(fits):
        if fit is None:
            continue
        d_fit, T_fit, tau = fit
        if not (np.linalg.norm(d_fit) >= 0.005 and tau < 1.0):
            continue
        _, v, a = _closed_form(np.array([tau * T_fit]), T_fit, d_fit)
        np.testing.assert_allclose(got[k, 3:6], v[0], rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(got[k, 6:], a[0], rtol=1e-9, atol=1e-12)
        s0, s1 = (minjerk_profile(v) for v in (tau, tau + H * dt / T_fit))
        np.testing.assert_allclose(got[k, :3], pos[k] + d_fit * (s1 - s0), atol=1e-12)
        checked += 1
    assert checked > 0.6 * T / dt
    mid = slice(int(0.3 * T / dt), int(0.9 * T / dt))          # a movement is fitted
    err = np.linalg.norm(got[mid, :3] - pos[mid.start + H:mid.stop + H], axis=1) / amp
    verr = np.linalg.norm(got[mid, 3:6] - vel[mid], axis=1) / (amp / T)
    # the coarse-to-fine grid search is not exact (it can settle in a neighbouring cell for a
    # few refits): bounds on the median and the 90th percentile, ~2x what it achieves
    assert np.median(err) < 2e-3 and np.quantile(err, 0.9) < 0.05
    assert np.median(verr) < 0.02 and np.quantile(verr, 0.9) < 0.25
    T_fits = np.array([f[1] for f in fits[mid]])
    assert np.median(np.abs(T_fits / T - 1)) < 0.04
    hold = np.linalg.norm(pos[mid.start + H:mid.stop + H] - pos[mid], axis=1) / amp
    assert np.median(err) < 0.02 * np.median(hold)
    over = int((T + 0.4) / dt)                                 # the movement is over
    np.testing.assert_allclose(got[over:, :3], pos[over:], atol=1e-12)
    np.testing.assert_allclose(got[over:, 3:], 0.0, atol=1e-9)
    # minjerk predicts the same positions and reports no rates
    plain = make_predictor("minjerk", H, dt, refit=refit, guard=False)
    np.testing.assert_array_equal(plain.predict_batch(pos, np.zeros_like(pos)), got[:, :3])
    assert not plain.reports_rates and np.all(plain.velocity == 0.0)


@pytest.mark.skipif(not MJT.is_dir(), reason=f"thesis MATLAB trajectories not found ({MJT}: "
                    "../shared is not part of the project)")
@pytest.mark.parametrize("name", ["mjt1", "mjt2"])
def test_rates_match_the_thesis_matlab_minimum_jerk_output(name):
    """mjt1 / mjt2 are single point-to-point movements (5 s, 2 s): during the movement the
    reported velocity and acceleration are MATLAB's, and the prediction is MATLAB's position H
    samples ahead."""
    d = np.loadtxt(MJT / f"{name}.csv", delimiter=",", skiprows=1)
    pos, vel, acc = d[:, 1:4], d[:, 4:7], d[:, 7:10]
    H = 50
    pred = make_predictor("minjerk-rates", H, 0.002)
    pred.reset(pos[0])
    rows = []
    for k in range(len(pos)):
        xh = pred.step(pos[k], np.zeros(3))
        rows.append(np.concatenate([xh, pred.velocity, pred.acceleration]))
    rows = np.array(rows)
    n = len(pos)
    mid = slice(int(0.25 * n), int(0.75 * n))
    vmax, amax = np.abs(vel).max(), np.abs(acc).max()
    dist = np.ptp(pos, axis=0).max()
    verr = np.abs(rows[mid, 3:6] - vel[mid]).max(axis=1) / vmax
    aerr = np.abs(rows[mid, 6:] - acc[mid]).max(axis=1) / amax
    xerr = np.abs(rows[mid, :3] - pos[mid.start + H:mid.stop + H]).max(axis=1) / dist
    assert np.median(verr) < 0.012 and np.quantile(verr, 0.9) < 0.08     # ~2x achieved
    assert np.median(aerr) < 0.08
    assert np.median(xerr) < 2e-3 and np.quantile(xerr, 0.9) < 0.01


def test_minjerk_predicts_the_end_of_a_point_to_point_movement():
    traj = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]], [0.0, 1.5])
    motion = traj.sample(500)
    pos = np.vstack([motion.position, np.repeat(motion.position[-1:], 300, axis=0)])
    frc = np.zeros_like(pos)
    H = 100
    mj = online_protocol(make_predictor("minjerk", H), pos, frc)
    cv = online_protocol(make_predictor("cv", H), pos, frc)
    # the last 45 % of the movement (deceleration): minjerk knows the motion stops. (From sample
    # 400 on, one misfitted refit block of 10 samples at 390-404, 16 mm off, falls inside or
    # outside the slice depending on when the fit takes over: spread or not.)
    sl = slice(420, 750 - H)
    e_mj = np.linalg.norm(mj["error"][sl], axis=1)
    e_cv = np.linalg.norm(cv["error"][sl], axis=1)
    assert np.sqrt(np.mean(e_mj**2)) < 0.15 * np.sqrt(np.mean(e_cv**2))


def _score_numpy(lag, X, durations, phases):
    """Residual and amplitude of the minimum-jerk fit for every (duration, phase) pair,
    ``(D, P)``, ``(D, P, 3)``, in numpy."""
    T = durations[:, None, None]                             # (D, 1, 1)
    tau = np.clip(phases[None, :, None] - lag[None, None, :] / T, 0, 1)   # (D, P, p)
    sc = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sc = sc - sc.mean(axis=2, keepdims=True)
    Xc = X - X.mean(axis=0)
    sxx = np.einsum("dpk,dpk->dp", sc, sc)
    sxy = np.einsum("dpk,kc->dpc", sc, Xc)                   # (D, P, 3)
    ok = sxx > 1e-12
    delta = np.where(ok[..., None], sxy / np.where(ok, sxx, 1.0)[..., None], 0.0)
    explained = np.where(ok, np.einsum("dpc,dpc->dp", sxy, delta), 0.0)
    return np.sum(Xc**2) - explained, delta


def _refit_numpy(lag, durations, phases, X):
    """The grid search in numpy: coarse grid, five zoomed 7 x 7 grids around the best cell."""
    Ts, taus = durations, phases
    lo_T, hi_T = Ts[0], Ts[-1]
    for _stage in range(6):
        resid, delta = _score_numpy(lag, X, Ts, taus)
        i, j = np.unravel_index(int(np.argmin(resid)), resid.shape)
        best = (delta[i, j], float(Ts[i]), float(taus[j]))
        dT = (Ts[min(i + 1, len(Ts) - 1)] - Ts[max(i - 1, 0)]) / 2 or Ts[i] * 0.1
        dtau = (taus[min(j + 1, len(taus) - 1)] - taus[max(j - 1, 0)]) / 2 or 0.05
        Ts = np.clip(np.linspace(Ts[i] - dT, Ts[i] + dT, 7), lo_T, hi_T)
        taus = np.clip(np.linspace(taus[j] - dtau, taus[j] + dtau, 7), 0.01, 1.0)
    return best


@pytest.mark.parametrize("window", [1.0, 0.2])
def test_compiled_grid_fit_matches_the_numpy_grid_search(window):
    # windows of noisy minimum-jerk movements at every phase, and at rest: the compiled grid
    # search finds the numpy grid search's cell (T, tau) and amplitude, to rounding
    pred = make_predictor("minjerk", 50, window=window)
    P = core.MJ_PARAMS
    lag = P.get(pred.core_arrays[0], "lag")
    idx = P.get(pred.core_arrays[0], "idx")
    assert idx[-1] == pred.n_win - 1                         # the newest sample is used
    np.testing.assert_allclose(lag, (pred.n_win - 1 - idx) * pred.dt)
    rng = np.random.default_rng(5)
    p = len(lag)
    n_moving = 0
    for trial in range(60):
        T = rng.uniform(0.5, 4.0)
        tau_now = rng.uniform(0.0, 1.3)
        amp = rng.uniform(-0.4, 0.4, 3) * (trial % 6 != 0)         # every 6th: at rest
        s = np.clip(tau_now - lag / T, 0, 1)
        X = rng.uniform(-0.5, 0.5, 3) + (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None] * amp
        X = X + rng.normal(0, 2e-4, (p, 3))
        d_ref, T_ref, tau_ref = _refit_numpy(lag, pred.durations, pred.phases, X)
        delta = np.empty(3)
        T_k, tau_k = core.refit_grid(np.ascontiguousarray(X), lag, pred.durations,
                                     pred.phases, P.view(pred.core_arrays[0], "W"),
                                     P.view(pred.core_arrays[0], "sxx"), delta)
        assert T_k == pytest.approx(T_ref, rel=1e-9) and tau_k == pytest.approx(tau_ref,
                                                                               rel=1e-9)
        np.testing.assert_allclose(delta, d_ref, rtol=1e-7, atol=1e-12)
        n_moving += np.linalg.norm(amp) > 0
    assert n_moving >= 40


def test_at_rest_and_bad_settings():
    pred = make_predictor("minjerk-rates", 20, min_motion=0.01)
    x = np.array([0.1, 0.2, 0.3])
    out = pred.predict_batch(np.tile(x, (300, 1)), np.zeros((300, 3)))
    np.testing.assert_array_equal(out, np.tile(x, (300, 1)))
    assert np.all(pred.velocity == 0.0) and np.all(pred.acceleration == 0.0)
    for bad, msg in (({"points": 3}, "points"), ({"t_min": 2.0, "t_max": 1.0}, "t_max"),
                     ({"window": -1.0}, "window"), ({"n_phases": 1}, "n_phases")):
        with pytest.raises(CocarryError, match=msg):
            make_predictor("minjerk", 20, **bad)


@pytest.mark.parametrize("refit", [10, 3])
def test_a_spread_fit_is_the_same_fit_taking_over_later(refit):
    """``spread`` runs the fit's six stages over the cycles after the refit instant: the movement
    in use is then exactly the one fitted within the refit cycle, from the same window, taking
    over ``ceil(6 / ceil(6 / refit)) - 1`` samples later (5 for refit 10, 2 for refit 3 with
    two stages per cycle); the phase is counted from the window, so once both use it they
    agree bit for bit."""
    traj = MinimumJerkTrajectory([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]], [0.0, 1.5])
    pos = traj.sample(500).position
    a = make_predictor("minjerk", 50, refit=refit, spread=False, guard=False)
    b = make_predictor("minjerk", 50, refit=refit, guard=False)
    a.reset(pos[0])
    b.reset(pos[0])
    per_cycle = -(-6 // refit)
    late = -(-6 // per_cycle) - 1
    fits_a, fits_b, out_a, out_b = [], [], [], []
    for x in pos:
        out_a.append(a.step(x, np.zeros(3)))
        out_b.append(b.step(x, np.zeros(3)))
        fits_a.append(a.fit)
        fits_b.append(b.fit)
    same, delayed = 0, 0
    for j in range(len(pos)):
        count = j + 1                       # samples stepped
        if fits_b[j] is None:
            continue
        if count % refit >= late:           # both use the fit of the last refit instant
            for u, v in zip(fits_a[j], fits_b[j], strict=True):
                np.testing.assert_array_equal(u, v)
            np.testing.assert_array_equal(out_a[j], out_b[j])
            same += 1
        elif fits_a[j - late] is not None:  # b still uses the previous instant's fit
            np.testing.assert_array_equal(fits_b[j][0], fits_a[j - late][0])
            assert fits_b[j][1] == fits_a[j - late][1]
            delayed += 1
    assert same > 200 and delayed > 200
