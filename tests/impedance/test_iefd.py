"""IEFD: MATLAB-default spectra, bounded fits, recovery of known systems."""

import numpy as np
import pytest
from scipy import signal

from cocarry.errors import CocarryError
from cocarry.impedance import iefd, mscohere, tfestimate
from cocarry.impedance.iefd import (
    IEFDWindowed,
    fit_axis,
    spectral_args,
    time_domain_fit,
    validate,
)


def test_matlab_default_segmentation():
    kw = spectral_args(10000)
    L = int(np.floor(10000 / 4.5))
    assert kw["nperseg"] == L == 2222 and kw["noverlap"] == 1111
    assert kw["nfft"] == 4096 and kw["detrend"] is False
    np.testing.assert_allclose(kw["window"], np.hamming(L))       # symmetric Hamming
    assert spectral_args(500)["nfft"] == 256                        # max(256, 2^nextpow2(L))
    # eight segments with 50 % overlap fit exactly
    assert (8 + 1) * (L // 2) <= 10000


def test_tfestimate_recovers_a_known_filter_with_unit_coherence():
    fs = 500.0
    rng = np.random.default_rng(0)
    u = rng.standard_normal(20000)
    b, a = signal.butter(2, 30, fs=fs)
    y = signal.lfilter(b, a, u)
    f, H = tfestimate(u, y, fs)
    _, Htrue = signal.freqz(b, a, worN=f, fs=fs)
    band = (f > 1) & (f < 100)
    np.testing.assert_allclose(H[band], Htrue[band], atol=0.02)
    _, c = mscohere(u, y, fs)
    assert c[band].min() > 0.98


def test_recovers_clean_msd_and_is_robust_to_noise(sim, rel):
    for noise, tol in ((False, 0.03), (True, 0.15)):
        fits = iefd(sim(1.2, 25.0, 600.0, noise))
        assert rel([f.stiffness for f in fits], 600) < tol
        assert rel([f.damping for f in fits], 25) < tol
        assert rel([f.mass for f in fits], 1.2) < tol
        assert all(f.coherence > 0.5 for f in fits)


def test_probe_band_need_not_be_given(sim, rel):
    for band in ((3.0, 5.0), (12.0, 18.0)):
        fits = iefd(sim(1.0, 30.0, 900.0, True, band=band, amplitude=0.003))
        assert rel([f.damping for f in fits], 30) < 0.10
        # measured (seed 0): D 1.1 %, M 7.1 %, K 5.1 % at 3–5 Hz; < 1 % at 12–18 Hz
        assert rel([f.mass for f in fits], 1.0) < 0.12
        assert rel([f.stiffness for f in fits], 900) < 0.15


def test_five_parameter_fit_recovers_a_grip():
    from cocarry.human import HumanArm, simulate_interaction
    from cocarry.impedance import Probe

    arm = HumanArm(1.0, 20.0, 500.0, grip=(3000.0, 40.0))
    tr = simulate_interaction(arm, 8.0, probe=Probe(band=(3, 20), n_tones=5))
    fits = iefd(tr, model="5")
    for f in fits:
        assert f.params5["k1"] == pytest.approx(3000, rel=0.2)
        assert f.params5["b1"] == pytest.approx(40, rel=0.2)
        assert f.stiffness == pytest.approx(500, rel=0.1)
        assert f.mass == pytest.approx(1.0, rel=0.1)
    # the three-parameter model cannot describe it: mass far off
    f3 = iefd(tr, model="3")
    assert abs(f3[0].mass - 1.0) > 0.2


def test_thesis_version_fails_on_its_own_data():
    """Thesis Table 3.6: on F = m·a the thesis fit returns near-zero mass; ours returns m."""
    from cocarry.trajectories import thesis_trajectory

    tr = thesis_trajectory("mjt3", mass=1.0)
    th = iefd(tr, cost="thesis")
    ls = time_domain_fit(tr, sign="applied")
    assert th[2] is None and np.isnan(ls[2]).all()            # z does not move in mjt3
    for j in (0, 1):
        assert th[j].mass < 0.3
        np.testing.assert_allclose(ls[j], [1.0, 0.0, 0.0], atol=1e-3)  # the data: mass only
    # eq. 3.34 validation (no mass term) cannot reproduce a force that is pure m·a
    fexp = validate(tr, th, thesis=True)
    f = tr.force[:, 0] - tr.force[:, 0].mean()
    assert np.std(f - (fexp[:, 0] - fexp[:, 0].mean())) > 0.5 * np.std(f)


def test_windowed_variant_tracks(sim, rel):
    tr = sim(1.2, 25.0, 600.0, True, duration=8.0)
    w = IEFDWindowed(window=4.0, hop=1.0).run(tr)
    assert np.isnan(w.stiffness[0]).all()
    assert rel(w.stiffness[-1], 600) < 0.15


def test_bad_input():
    with pytest.raises(CocarryError, match="model"):
        fit_axis(np.zeros(100), np.zeros(100), 500.0, model="4")
    with pytest.raises(CocarryError, match="cost"):
        fit_axis(np.zeros(100), np.zeros(100), 500.0, cost="abs")
    with pytest.raises(CocarryError, match="too few"):
        spectral_args(10)
    with pytest.raises(CocarryError):
        IEFDWindowed(window=0.05)
    # a force unrelated to the motion (no coherence): no estimate rather than a wrong one
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.standard_normal(4000)) * 1e-4
    f = 0.3 * rng.standard_normal(4000)
    assert not fit_axis(x, f, 500.0).ok
    with pytest.raises(CocarryError, match="sign"):
        fit_axis(x, f, 500.0, sign="up")


def test_five_parameter_fit_on_a_rigid_grip_arm(sim, rel):
    """On a three-parameter arm the five-parameter fit finds the arm (a stiff grip)."""
    for noise, tol in ((False, 0.03), (True, 0.15)):
        fits = iefd(sim(1.2, 25.0, 600.0, noise), model="5")
        assert rel([f.mass for f in fits], 1.2) < tol
        assert rel([f.damping for f in fits], 25) < tol
        assert rel([f.stiffness for f in fits], 600) < tol


def test_estimate_rejects_bad_trajectories():
    from cocarry.impedance import estimate
    from cocarry.trajectories import Trajectory

    t = np.arange(200) * 0.002
    t[100:] += 0.01                                   # a gap: not uniformly sampled
    tr = Trajectory(t=t, position=np.zeros((200, 3)), force=np.zeros((200, 3)))
    with pytest.raises(CocarryError, match="uniform"):
        estimate(tr, "iefd")
    short = Trajectory(t=np.arange(40) * 0.002, position=np.zeros((40, 3)),
                       force=np.zeros((40, 3)))
    with pytest.raises(CocarryError, match="too few"):
        iefd(short)
    with pytest.raises(CocarryError, match="non-finite"):
        Trajectory(t=np.arange(3.0), position=[[0, 0, np.inf]] * 3)


def test_without_a_probe_iefd_sees_the_robot_not_the_arm():
    """Closed loop, no probe: X follows F through the robot's admittance (negative mass)."""
    from cocarry.human import HumanArm, simulate_interaction, task_intention
    from cocarry.impedance import estimate
    from cocarry.trajectories import SensorNoise

    intent = task_intention([0, 0, 0], [0.3, -0.2, 0.15], 1.0, 2.0, 6.0)
    arm = HumanArm(1.0, 20.0, 500.0, intention=intent, noise=SensorNoise(seed=0))
    tr = simulate_interaction(arm, 6.0, probe=None, admittance_mass=8.0)
    track = estimate(tr, "iefd", track=False)
    assert np.isnan(track.final.stiffness).all()
    assert all("negative mass" in w for w in track.info["warnings"])
    online = estimate(tr, "online")
    # nothing excites the arm: the prior is not reported as an estimate, but refused with reasons
    assert np.isnan(online.final.stiffness).all() and np.isnan(online.final.mass).all()
    for ax in "xyz":
        mine = [w for w in online.info["warnings"] if w.startswith(f"axis {ax}")]
        assert any("no motion in the estimation band" in w for w in mine)
        assert "no power above 2.5 Hz" in online.info["undetermined"][ax]["stiffness"]


def test_iefd_std_is_calibrated(sim):
    """Over noise realisations the IEFD error divided by its reported std has RMS ≈ 1 (the
    refusal rule of cocarry.impedance.determinability relies on it)."""
    from cocarry.impedance import iefd

    M, D, K = 1.2, 12.0, 120.0          # a soft arm: K's std is ~5 % here
    z = []
    for seed in range(4):
        for fit in iefd(sim(M, D, K, True, seed=seed)):
            z += [(fit.stiffness - K) / fit.std[2], (fit.mass - M) / fit.std[0],
                  (fit.damping - D) / fit.std[1]]
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.5 < rms < 1.8, rms


def test_no_leakage_bias_on_a_soft_arm(sim, rel):
    """Noise-free soft arm on a short record: the windowed-regressor fit has no main-lobe
    leakage bias on K (fitting the Z bins as if exact at their own frequency had several %)."""
    from cocarry.impedance import iefd

    fits = iefd(sim(1.2, 12.0, 120.0, False))
    assert rel([f.stiffness for f in fits], 120.0) < 0.03
    assert rel([f.mass for f in fits], 1.2) < 0.01
