"""The compiled estimators (cocarry.core.est_*) against references that are not themselves:
the fixtures recorded before the port, batch least squares and a brute-force change point in
numpy, scipy's filter and numpy's linear algebra; and the same source run without numba."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from cocarry.core import small as est_linalg
from cocarry.core.entry import call_est_reset, call_est_step
from cocarry.core.est_common import KIND, OUT
from cocarry.core.estimator import estimator_run
from cocarry.errors import CocarryError
from cocarry.impedance import CausalFilter, OnlineRLS, make_estimator

REF = Path(__file__).resolve().parents[1] / "data" / "reference" / "replays.npz"
CHANGES = Path(__file__).resolve().parent / "data" / "online_changes.npz"
DT = 0.002


def _rows(est, x, f, stds=False):
    out = []
    for xk, fk in zip(x, f, strict=True):
        e = est.step(xk, fk)
        r = [e.mass, e.damping, e.stiffness]
        out.append(np.concatenate(r + ([e.mass_std, e.damping_std, e.stiffness_std]
                                       if stds else [])))
    return np.array(out)


# ---------------------------------------------------------------- recorded before the port
def test_closed_loop_replays_are_reproduced():
    """tests/data/reference/replays.npz (2000 samples of the thesis-ch6 closed loop, recorded
    with the Python classes). Tolerance 1e-9 relative: the core does the same arithmetic in
    another association order (measured: 1.1e-13 N·s/m, 2.3e-13 N/m)."""
    d = np.load(REF)
    x, f = d["x"], d["f"]
    vd = make_estimator("variable-damping", DT, mass=3.0, b_c=0.0, p_max=0.02, p_min=-0.02)
    got, want = _rows(vd, x, f), d["est/variable-damping"]
    assert np.ptp(want[:, 3:6]) > 10            # the damping law is exercised
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    got, want = _rows(make_estimator("online", DT), x, f), d["est/online"]
    assert np.ptp(want, axis=0).max() > 100     # the RLS moves on two axes
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", ["default-soft", "default-mid", "marginal-inflate", "no-refit",
                                  "no-carry-mass", "single-bank"])
def test_online_change_fixtures_are_reproduced(case):
    """tests/impedance/data/online_changes.npz (record_online.py: the Python OnlineRLS on
    probed humans whose stiffness doubles). Every detected change at the same sample; the
    estimates and stds within 1e-12 relative, or 1e-5 relative in the cases with the
    change-point refit: its (3 + 4)-column solve with the 1e-9 ridge on the filter-transient
    columns amplifies the last-bit differences of another summation order (measured: 2.3e-7,
    3.2e-7 for the std)."""
    d = np.load(CHANGES)
    inp = str(d[f"{case}/input"])
    x, f = d[f"{inp}/x"], d[f"{inp}/f"]
    est = make_estimator("online", DT, **json.loads(str(d[f"{case}/settings"])))
    got, changes, seen = [], [], 0
    for k in range(len(x)):
        e = est.step(x[k], f[k])
        got.append(np.concatenate([e.mass, e.damping, e.stiffness, e.mass_std, e.damping_std,
                                   e.stiffness_std]))
        if est.changes > seen:
            changes.append(k)
            seen = est.changes
    want = d[f"{case}/out"]
    np.testing.assert_array_equal(changes, d[f"{case}/changes"])
    refits = case in ("default-soft", "default-mid", "no-carry-mass")
    rtol = 1e-5 if refits else 1e-12
    np.testing.assert_allclose(np.array(got), want, rtol=rtol, atol=rtol * 1e-3)
    if refits:
        assert est.last_change_delay is not None and 0 < est.last_change_delay <= 2.0


# ---------------------------------------------------------------- independent references
def _band_passed_rows(x, f, dt=DT, band=(3.0, 40.0)):
    """The online estimator's regression written in numpy/scipy: the band-pass of both signals
    from the first sample, five-point differences at k − 2 for k = 4 … n − 1. Returns the
    filter, its high-pass section count, φ ``(n − 4, 3 axes, [x, ẋ, ẍ])`` and y = −B f(k − 2)."""
    hp = signal.butter(4, band[0], "highpass", fs=1 / dt, output="sos")
    lp = signal.butter(2, band[1], "lowpass", fs=1 / dt, output="sos")
    sos = np.vstack([hp, lp])
    b = signal.sosfilt(sos, np.hstack([x - x[0], f - f[0]]), axis=0)
    xb, fb = b[:, :3], b[:, 3:]
    n = len(xb)
    xm = [xb[4 - i:n - i] for i in range(5)]                # x(k − i)
    v = (-xm[0] + 8 * xm[1] - 8 * xm[3] + xm[4]) / (12 * dt)
    a = (-xm[0] + 16 * xm[1] - 30 * xm[2] + 16 * xm[3] - xm[4]) / (12 * dt**2)
    return sos, len(hp), np.stack([xm[2], v, a], axis=2), -fb[2:n - 2]


def test_online_is_exponentially_weighted_least_squares(sim):
    """Without the fast bank and with every sample used, the RLS estimate after n updates is
    the minimiser of Σ λ^(n−k) (y_k − φ_kᵀθ)² + λⁿ (θ − θ0)ᵀ P0⁻¹ (θ − θ0): solved here in
    numpy on scipy-filtered data. Tolerance 1e-6 relative (the normal equations' conditioning;
    measured below 1e-9)."""
    tr = sim(1.2, 25.0, 600.0, True)
    x, f = tr.position, tr.force
    prior, prior_std = np.array([1.5, 30.0, 600.0]), np.array([2.0, 40.0, 800.0])
    est = OnlineRLS(DT, tau_fast=None, changepoint_window=None, min_excitation=0.0,
                    prior=prior, prior_std=prior_std)
    _, _, Phi, Y = _band_passed_rows(x, f)
    lam = np.exp(-DT / est.tau)
    th0, P0i = prior[::-1], np.diag(prior_std[::-1] ** -2.0)      # order K, D, M
    for n in (len(Y) // 3, len(Y)):
        est.reset()
        for k in range(n + 4):
            est.step(x[k], f[k])
        raw, _ = est.raw()
        w = lam ** np.arange(n)[::-1]
        for ax in range(3):
            A = Phi[:n, ax].T @ (Phi[:n, ax] * w[:, None]) + lam**n * P0i
            b = Phi[:n, ax].T @ (w * Y[:n, ax]) + lam**n * P0i @ th0
            np.testing.assert_allclose(raw[ax, ::-1], np.linalg.solve(A, b), rtol=1e-6)
    # and it is the arm (the fit is a fit of something): 1.2 kg, 25 N·s/m, 600 N/m
    np.testing.assert_allclose(raw, np.tile([1.2, 25.0, 600.0], (3, 1)), rtol=0.05)


def _brute_force_refit(Phi, Y, psi, blk, tau, th0, p0, dt=DT):
    """The change point as the block boundary minimising the SSE of two separate least-squares
    fits (numpy lstsq at every candidate); then the forgetting-weighted fit after it with the
    filter's zero-input responses ``psi`` as nuisance columns, regularised by the prior
    ``N(th0, diag(p0))`` on θ and a ridge of 1e-9 × the nuisance block's mean diagonal (the
    short post-change segment makes the nuisance columns nearly collinear: the ridge is part of
    the method). Scaled units throughout. Returns (rows after the change, θ)."""
    n = len(Y)
    best, k_best = np.inf, None
    for k in range(2 * blk, n - 2 * blk + 1, blk):
        sse = 0.0
        for part in (slice(0, k), slice(k, n)):
            th = np.linalg.lstsq(Phi[part], Y[part], rcond=None)[0]
            sse += np.sum((Y[part] - Phi[part] @ th) ** 2)
        if sse < best:
            best, k_best = sse, k
    m = n - k_best
    R = np.hstack([Phi[k_best:], psi[:m]])
    w = np.exp(-np.arange(m)[::-1] * dt / tau)
    G = R.T @ (R * w[:, None])
    rhs = R.T @ (w * Y[k_best:])
    G[:3, :3] += np.diag(1 / p0)
    rhs[:3] += th0 / p0
    npsi = psi.shape[1]
    G[3:, 3:] += 1e-9 * np.trace(G[3:, 3:]) / npsi * np.eye(npsi)
    return m, np.linalg.solve(G, rhs)[:3]


def test_changepoint_refit_matches_a_brute_force_split(sim):
    """A noise-free soft arm whose stiffness doubles at 4 s: at the first change detected after
    it the slow bank is refitted; the delay it reports and its new (K, D, M) must be those of
    the brute-force split of the buffered data and the regularised nuisance fit written here in
    numpy (inputs: the band-passed data, scipy's zero-input responses, the prior and the fast
    bank's estimate; the mass not carried over). Tolerance 1e-6 relative (measured 1e-9)."""
    tr = sim(1.2, 12.0, 110.0, False, duration=6.0, stiffen=(4.0, 220.0))
    x, f = tr.position, tr.force
    est = OnlineRLS(DT, min_excitation=0.0, carry_mass=False)
    sos, n_hp, Phi, Y = _band_passed_rows(x, f)
    for k in range(len(x)):
        before, seen = est.raw()[0], est.changes
        est.step(x[k], f[k])
        if est.changes > seen and k * DT > 4.0:      # the first detection after the change
            break
    assert est.changes > seen and k * DT < 5.0, "the change was not detected"
    nbuf, blk = 1000, int(round(0.025 / DT))
    rows = slice(max(0, k - 4 + 1 - nbuf), k - 4 + 1)          # the buffer at detection
    psi = []
    for i in range(n_hp):
        for r in range(2):
            zi = np.zeros((len(sos), 2))
            zi[i, r] = 1.0
            psi.append(signal.sosfilt(sos, np.zeros(nbuf + 8), zi=zi)[0])
    psi = np.array(psi).T
    psi /= np.abs(psi).max(axis=0)
    w0 = 2 * np.pi * np.sqrt(3.0 * 40.0)
    scale = np.array([w0**2, w0, 1.0])                          # the documented column scaling
    p0 = (np.array([800.0, 40.0, 2.0]) / scale) ** 2            # the default prior_std (K, D, M)
    after = est.raw()[0]
    refitted = [ax for ax in range(3) if not np.allclose(after[ax], before[ax], rtol=1e-3)]
    assert len(refitted) == est.changes - seen, (before, after)
    for ax in refitted:
        th_fast = est.theta[3 + ax]                              # the fast bank: the refit prior
        m, theta = _brute_force_refit(Phi[rows, ax] * scale, Y[rows, ax], psi, blk, est.tau,
                                      th_fast, p0)
        np.testing.assert_allclose(after[ax, ::-1], theta * scale, rtol=1e-6)
        # the split is near the true change time (4 s) and K near its new value
        assert abs((k - 2 - m) * DT - 4.0) < 0.1
    # the reported delay is the last refit's (axes are refitted in order x, y, z)
    assert est.last_change_delay == pytest.approx(m * DT, abs=1e-12)


def test_causal_filter_is_scipys_sosfilt():
    sos = signal.butter(4, [3.0, 40.0], "bandpass", fs=500.0, output="sos")
    u = np.random.default_rng(0).standard_normal((400, 2))
    filt = CausalFilter(sos, 2)
    got = np.array([filt(uk) for uk in u])
    np.testing.assert_allclose(got, signal.sosfilt(sos, u, axis=0), rtol=1e-12, atol=1e-14)
    filt.reset(u[0])
    got = np.array([filt(uk) for uk in u])
    zi = signal.sosfilt_zi(sos)[:, :, None] * u[0]
    np.testing.assert_allclose(got, signal.sosfilt(sos, u, axis=0, zi=zi)[0], rtol=1e-12,
                               atol=1e-14)
    for bad in ((np.zeros((2, 5)), 2), (sos * 2.0, 2), (sos, 0), (sos, 1.5)):
        with pytest.raises(CocarryError):
            CausalFilter(*bad)
    with pytest.raises(CocarryError, match="shape"):
        filt(np.zeros(3))


@pytest.mark.parametrize("n", [3, 7])
def test_small_linear_algebra_against_numpy(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        A = rng.standard_normal((n, n))
        b = rng.standard_normal(n)
        x, inv = np.empty(n), np.empty((n, n))
        assert est_linalg.solve(A, b, x) and est_linalg.inverse(A, inv)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(inv, np.linalg.inv(A), rtol=1e-9, atol=1e-9)
        S = A + A.T
        w, V = np.empty(n), np.empty((n, n))
        est_linalg.sym_eig(S, w, V)
        np.testing.assert_allclose(np.sort(w), np.linalg.eigvalsh(S), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(V @ np.diag(w) @ V.T, S, atol=1e-12)
        np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-12)
    singular = np.ones((n, n))
    assert not est_linalg.solve(singular, np.ones(n), np.empty(n))
    assert not est_linalg.inverse(np.full((n, n), np.nan), np.empty((n, n)))


# ---------------------------------------------------------------- the compiled entry points
def test_dispatcher_runs_the_objects_own_arrays(sim):
    """The entries / estimator_run on core_arrays give what the object's step gives, for the
    compiled kinds and the Python call-back kind."""
    tr = sim(1.0, 20.0, 500.0, True, duration=3.0)
    x, f = np.ascontiguousarray(tr.position), np.ascontiguousarray(tr.force)
    for name in ("variable-damping", "online"):
        a, b = make_estimator(name, DT), make_estimator(name, DT)
        want = _rows(a, x, f, stds=name == "online")
        out = np.empty((len(x), OUT.size))
        call_est_reset(b.core_entries[1], *b.core_arrays)
        estimator_run(b.core_entries[0], *b.core_arrays, x, f, out)
        ix = OUT.ix
        cols = [ix.mass, ix.damping, ix.stiffness]
        if name == "online":
            cols += [ix.mass_std, ix.damping_std, ix.stiffness_std]
        np.testing.assert_array_equal(np.hstack([out[:, c] for c in cols]), want)
        assert np.all(out[:, ix.valid] == 1)
    iefd = make_estimator("iefd", DT, window=2.0, hop=0.5)
    ref = make_estimator("iefd", DT, window=2.0, hop=0.5)
    out = np.empty(OUT.size)
    call_est_reset(iefd.core_entries[1], *iefd.core_arrays)
    for xk, fk in zip(x, f, strict=True):
        out[:] = 0.0
        call_est_step(iefd.core_entries[0], *iefd.core_arrays, xk, fk, out)
        e = ref.step(xk, fk)
    assert iefd._k == len(x)                                # the object itself was stepped
    np.testing.assert_array_equal(out[OUT.ix.stiffness], e.stiffness)
    assert np.isfinite(e.stiffness).all()
    const = make_estimator("bayes", DT)
    assert const.core_arrays[0][0] == KIND["python"]


def test_online_bad_settings_and_samples():
    for kw in ({"band": (3.0,)}, {"band": "ab"}, {"prior": "abc"}, {"prior_std": (1, 0, 1)},
               {"changepoint_window": 0.1}, {"block": 0.0}, {"test": "t"},
               {"restart": "again"}, {"min_excitation": -1.0}, {"tau": float("nan")}):
        with pytest.raises(CocarryError):
            OnlineRLS(**kw)
    est = OnlineRLS()
    for x in ([0, 0, np.inf], [[0, 0, 0]], "abc"):
        with pytest.raises((CocarryError,)):
            est.step(x, np.zeros(3))


_NO_JIT = """
import json, sys
import numpy as np
from cocarry.core.est_common import OUT
from cocarry.core.entry import call_est_reset
from cocarry.core.estimator import estimator_run
from cocarry.impedance import make_estimator
d = np.load(sys.argv[1])
out = {}
for name, settings in json.loads(sys.argv[3]):
    est = make_estimator(name, 0.002, **settings)
    rows = []
    for xk, fk in zip(d["x"], d["f"]):
        e = est.step(xk, fk)
        rows.append(np.concatenate([e.mass, e.damping, e.stiffness]))
    out[name] = np.array(rows)
    out[name + "/changes"] = np.array(getattr(est, "changes", 0))
    run = np.empty((len(d["x"]), OUT.size))          # the dispatcher's path
    call_est_reset(est.core_entries[1], *est.core_arrays)
    estimator_run(est.core_entries[0], *est.core_arrays, d["x"], d["f"], run)
    out[name + "/run"] = run
np.savez(sys.argv[2], **out)
"""


def test_the_same_source_runs_without_numba(sim, tmp_path):
    """NUMBA_DISABLE_JIT=1 runs the core as plain Python: the same results as compiled, to
    rounding (1e-9 relative: LLVM and CPython may round a few operations differently, which
    the refit's solve amplifies), and the same detected changes."""
    tr = sim(1.2, 12.0, 110.0, False, duration=5.0, stiffen=(3.5, 220.0))
    x, f = tr.position[:2200], tr.force[:2200]
    cases = [("variable-damping", {"p_max": 0.05}), ("online", {}),
             ("online", {"test": "marginal", "restart": "inflate", "tau_fast": 0.2}),
             ("iefd", {"window": 1.0, "hop": 0.5})]           # the python call-back kind
    np.savez(tmp_path / "in.npz", x=x, f=f)
    src = Path(__file__).resolve().parents[2] / "src"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1",
               PYTHONPATH=os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")]))
    for i, case in enumerate(cases):
        res = subprocess.run([sys.executable, "-c", _NO_JIT, str(tmp_path / "in.npz"),
                              str(tmp_path / f"out{i}.npz"), json.dumps([case])],
                             env=env, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        plain = np.load(tmp_path / f"out{i}.npz")
        est = make_estimator(case[0], DT, **case[1])
        np.testing.assert_allclose(_rows(est, x, f), plain[case[0]], rtol=1e-9, atol=1e-9)
        assert int(plain[case[0] + "/changes"]) == getattr(est, "changes", 0)
        if case[0] == "online":
            assert est.changes > 0               # the detection and restart ran in both
        run = np.empty((len(x), OUT.size))
        call_est_reset(est.core_entries[1], *est.core_arrays)
        estimator_run(est.core_entries[0], *est.core_arrays, np.ascontiguousarray(x),
                      np.ascontiguousarray(f), run)
        np.testing.assert_allclose(run, plain[case[0] + "/run"], rtol=1e-9, atol=1e-9)
        assert np.isfinite(run[-1, OUT.ix.stiffness]).all()
