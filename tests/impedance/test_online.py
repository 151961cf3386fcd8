"""The online estimator against the simulated human."""

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.impedance import ImpedanceEstimate, OnlineRLS, estimate, make_estimator
from cocarry.trajectories import Trajectory


def test_recovers_clean_mass_spring_damper(sim, rel):
    tr = sim(1.2, 25.0, 600.0, False)
    fin = estimate(tr, "online").final
    assert rel(fin.stiffness, 600) < 0.02
    assert rel(fin.damping, 25) < 0.02
    assert rel(fin.mass, 1.2) < 0.02


@pytest.mark.parametrize("M, D, K", [(0.6, 50.0, 1400.0), (2.4, 8.0, 150.0)])
def test_noise_degrades_gracefully(sim, rel, M, D, K):
    clean = estimate(sim(M, D, K, False), "online")
    noisy = estimate(sim(M, D, K, True), "online")
    assert rel(clean.final.stiffness, K) < 0.03
    assert rel(noisy.final.stiffness, K) < 0.15          # realistic UR10e noise
    assert rel(noisy.final.damping, D) < 0.10
    assert rel(noisy.at(3.0).stiffness, K) < 0.25          # 2 s after motion onset
    # the reported std is of the size of the actual error
    err = np.abs(noisy.final.stiffness - K)
    assert np.all(err < 4 * noisy.final.stiffness_std + 0.02 * K)


def test_follows_a_step_in_stiffness(sim, rel):
    tr = sim(1.0, 20.0, 400.0, True, duration=7.0, stiffen=(4.0, 800.0))
    track = estimate(tr, "online")
    assert rel(track.at(3.99).stiffness, 400) < 0.10
    assert rel(track.at(5.0).stiffness, 800) < 0.10     # within 1 s
    assert track.info["changes_detected"] >= 3


def test_without_excitation_the_prior_is_kept():
    est = OnlineRLS()
    for _ in range(500):
        e = est.step(np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(e.stiffness, 600.0)
    assert np.all(e.stiffness_std > 500)


def test_contract_and_bad_input():
    est = make_estimator("online", dt=0.002)
    e = est.step(np.zeros(3), np.zeros(3))
    assert isinstance(e, ImpedanceEstimate)
    assert e.stiffness.shape == (3,) and e.mass_std.shape == (3,)
    with pytest.raises(CocarryError, match="finite"):
        est.step([np.nan, 0, 0], np.zeros(3))
    with pytest.raises(CocarryError, match="shape"):
        est.step(np.zeros(2), np.zeros(3))
    for kw in ({"band": (10, 5)}, {"tau": 0.0}, {"tau_fast": 5.0}, {"dt": -1},
               {"prior": (1, 2)}, {"highpass_order": 0}):
        with pytest.raises(CocarryError):
            OnlineRLS(**kw)
    with pytest.raises(CocarryError, match="method"):
        make_estimator("kalman")
    # unknown settings: CocarryError naming the key and the valid ones, for every method
    with pytest.raises(CocarryError, match=r"bad settings for online: 'lam'.*valid: .*tau"):
        make_estimator("online", lam=2)
    for name in ("variable-damping", "iefd", "iefd5", "bayes"):
        with pytest.raises(CocarryError, match=f"bad settings for {name}: 'nonsense'"):
            make_estimator(name, nonsense=1)
    with pytest.raises(CocarryError, match="bad settings for iefd: 'model'"):
        make_estimator("iefd", model="5")
    short = Trajectory(t=np.arange(5) * 0.002, position=np.zeros((5, 3)), force=np.zeros((5, 3)))
    with pytest.raises(CocarryError, match="too few"):
        estimate(short, "online")
    noforce = Trajectory(t=np.arange(50) * 0.002, position=np.zeros((50, 3)))
    with pytest.raises(CocarryError, match="force"):
        estimate(noforce, "online")


def test_step_refit_is_unbiased_on_clean_data(sim, rel):
    """Noise-free soft arm, K doubles: the change-point refit (with the band-pass transient as
    nuisance terms) is unbiased one second after the step; without the refit it is not."""
    tr = sim(1.2, 12.0, 110.0, False, duration=6.0, stiffen=(4.0, 220.0))
    track = estimate(tr, "online")
    assert rel(track.at(5.0).stiffness, 220) < 0.02
    old = estimate(tr, "online", changepoint_window=None)
    assert rel(old.at(5.0).stiffness, 220) > 0.03
