"""Bayesian stiffness (eqs. 3.18-3.28) and the perturbation probe."""

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.impedance import BayesStiffness, Probe, estimate, make_estimator


def test_posterior_is_eq_3_26():
    est = BayesStiffness(mu0=300.0, sigma0=100.0, sigma=50.0, v_min=0.0, cutoff=240.0)
    n, s2, s02 = est.n, 50.0**2, 100.0**2
    est.n = np.array([10.0, 0.0, 1.0])
    est.total = np.array([10 * 500.0, 0.0, 400.0])
    e = est.estimate()
    n = est.n
    want = (n * s02 * np.array([500.0, 0, 400.0]) + s2 * 300.0) / (n * s02 + s2)
    np.testing.assert_allclose(e.stiffness, want)
    np.testing.assert_allclose(e.stiffness_std, np.sqrt(s2 * s02 / (n * s02 + s2)))
    assert e.stiffness[1] == 300.0 and e.mass is None and e.damping is None


def test_recovers_a_pure_spring_with_a_still_intention():
    # f = K (x_h − x), x_h fixed: −Δf/Δx = K exactly
    K = np.array([200.0, 600.0, 1200.0])
    t = np.arange(3000) * 0.002
    x = 0.01 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(3)
    f = K * (0.05 - x)
    est = make_estimator("bayes", sigma=100.0)
    for xk, fk in zip(x, f, strict=True):
        e = est.step(xk, fk)
    np.testing.assert_allclose(e.stiffness, K, rtol=0.02)
    assert np.all(e.stiffness_std < 5)
    # the interval shrinks with the number of observations
    assert np.all(np.diff([est.sigma / np.sqrt(n) for n in (10, 100, 1000)]) < 0)


def test_bayes_on_a_moving_human_is_overconfident_and_flagged(sim):
    """With damping, mass and a moving intention, Δf/Δx is not K: the estimate is biased
    (measured: K = −343…−591 ± 43 N/m for a true 600), the interval is overconfident — the truth
    lies far outside μ ± 3σ on every axis — and ``estimate`` says so in its warnings."""
    tr = sim(1.2, 25.0, 600.0, False)
    track = estimate(tr, "bayes")
    fin = track.final
    assert np.all(np.abs(fin.stiffness - 600.0) > 3 * fin.stiffness_std)   # overconfident
    assert np.all(fin.stiffness < 0)                                       # and wrong in sign
    warn = track.info["warnings"]
    for ax in "xyz":
        assert any(w.startswith(f"axis {ax}: bayes stiffness") and "R²" in w for w in warn)
        assert any(w.startswith(f"axis {ax}:") and "negative stiffness" in w for w in warn)
    with pytest.raises(CocarryError):
        BayesStiffness(sigma=0.0)
    with pytest.raises(CocarryError):
        BayesStiffness(cutoff=300.0)


def test_bayes_warnings_stay_quiet_on_a_spring_it_recovers():
    from cocarry.trajectories import Trajectory

    K = np.array([200.0, 600.0, 1200.0])
    t = np.arange(5000) * 0.002
    x = 0.02 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(3)
    f = K * (0.05 - x) + 0.2 * np.random.default_rng(1).standard_normal(x.shape)
    track = estimate(Trajectory(t=t, position=x, force=f), "bayes", cutoff=5.0)
    np.testing.assert_allclose(track.final.stiffness, K, rtol=0.01)
    assert track.info["warnings"] == []


def test_bayes_warns_when_the_halves_of_the_record_disagree():
    from cocarry.trajectories import Trajectory

    t = np.arange(6000) * 0.002
    x = 0.02 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(3)
    K = np.where(t < 6.0, 300.0, 900.0)[:, None]            # the arm stiffens half-way
    track = estimate(Trajectory(t=t, position=x, force=K * (0.05 - x)), "bayes", sigma=100.0)
    assert sum("two halves" in w for w in track.info["warnings"]) == 3


@pytest.mark.parametrize("kw", [{"mu0": -500.0}, {"mu0": float("nan")}, {"mu0": "a"},
                                {"sigma0": 0.0}, {"sigma": -1.0}, {"v_min": -0.1},
                                {"memory": 0.0}])
def test_bayes_rejects_impossible_settings(kw):
    with pytest.raises(CocarryError, match=next(iter(kw))):
        BayesStiffness(**kw)


@pytest.mark.parametrize("kind", ["multisine", "noise", "chirp", "sine"])
def test_probe_amplitude_band_and_derivatives(kind):
    band = (4.0, 12.0)
    p = Probe(amplitude=0.003, band=band, kind=kind, fade=0.0, period=5.0)
    t = np.arange(0, 5.0, 0.001)
    x, v, a = p.sample(t)
    np.testing.assert_allclose(np.abs(x).max(axis=0), 0.003, rtol=1e-6)
    np.testing.assert_allclose(np.gradient(x, t, axis=0)[5:-5], v[5:-5],
                               atol=2e-3 * np.abs(v).max())
    np.testing.assert_allclose(np.gradient(v, t, axis=0)[5:-5], a[5:-5],
                               atol=2e-3 * np.abs(a).max())
    spec = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(len(t), 0.001)
    inband = (f >= band[0] - 0.3) & (f <= band[1] + 0.3)
    assert spec[inband].sum() / spec.sum() > 0.99
    # periodic and the controller's sequence is the same signal
    np.testing.assert_allclose(p.offset(1.234), p.offset(1.234 + 5.0), atol=1e-12)
    np.testing.assert_allclose(p.sequence(10, 0.002), p.sample(np.arange(10) * 0.002)[0])


def test_multisine_axes_are_uncorrelated_and_fade_in():
    p = Probe(start=1.0, fade=0.5)
    x = p.sample(np.arange(1.5, 11.5, 0.001))[0]
    c = np.corrcoef(x.T)
    assert np.abs(c[np.triu_indices(3, 1)]).max() < 0.02
    assert np.all(p.offset(0.9) == 0)
    assert np.all(np.abs(p.offset(1.25)) <= 0.5 * 0.004 + 1e-12)


@pytest.mark.parametrize("kw", [{"band": (5, 3)}, {"band": (0, 3)}, {"kind": "square"},
                                {"amplitude": -0.001}, {"amplitude": 0.5}, {"n_tones": 0},
                                {"band": (0.1, 3)}, {"axes": (True, False)}])
def test_probe_rejects_bad_settings(kw):
    with pytest.raises(CocarryError):
        Probe(**kw)


def test_bayes_degrades_gracefully_with_noise():
    K = np.array([200.0, 600.0, 1200.0])
    t = np.arange(5000) * 0.002
    x = 0.02 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(3)
    rng = np.random.default_rng(1)
    errs = []
    for std in (0.0, 0.05, 0.2):
        f = K * (0.05 - x) + std * rng.standard_normal(x.shape)
        est = BayesStiffness(sigma=2000.0, cutoff=5.0)
        for xk, fk in zip(x, f, strict=True):
            e = est.step(xk, fk)
        errs.append(np.max(np.abs(e.stiffness / K - 1)))
    assert errs[0] < 0.01 and errs[1] < 0.02 and errs[2] < 0.03
