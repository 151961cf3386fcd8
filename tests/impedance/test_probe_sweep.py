"""Default settings, probe band/amplitude/type unknown to the estimators: every parameter is
either reported within 25 % of the truth or refused (null) with a physical reason."""

import numpy as np
import pytest

from cocarry.impedance import estimate

HEAVY_SOFT = (2.5, 10.0, 150.0)
MID = (1.0, 20.0, 500.0)
STIFF = (0.6, 50.0, 1400.0)
CASES = [  # (human, band Hz, amplitude m, kind)
    (HEAVY_SOFT, (3.0, 5.0), 0.005, "multisine"),
    (HEAVY_SOFT, (15.0, 20.0), 0.002, "chirp"),
    (HEAVY_SOFT, (15.0, 20.0), 0.005, "multisine"),
    (MID, (10.0, 20.0), 0.002, "chirp"),
    (STIFF, (3.0, 20.0), 0.003, "multisine"),
    (MID, (8.0, 8.0), 0.004, "sine"),
]


@pytest.mark.parametrize("human, band, amp, kind", CASES)
def test_reported_or_refused_with_reason(sim, human, band, amp, kind):
    M, D, K = human
    tr = sim(M, D, K, True, band=band, amplitude=amp, kind=kind, seed=3)
    for method in ("online", "iefd"):
        track = estimate(tr, method, **({"track": False} if method == "iefd" else {}))
        fin, und = track.final, track.info["undetermined"]
        eb = track.info["excited_band"]
        for j, ax in enumerate("xyz"):
            # the excited band found from the data lies on the probe's band (a chirp with a
            # 10-s period sweeps only part of its band in a 6-s record; ±1 Welch bin)
            assert band[0] - 1.01 <= eb[ax][0] <= eb[ax][1] <= band[1] + 1.01, (method, eb)
            for name, truth in (("stiffness", K), ("damping", D), ("mass", M)):
                v = getattr(fin, name)[j]
                if np.isfinite(v):
                    assert abs(v / truth - 1) <= 0.25, (method, ax, name, v, truth)
                else:
                    assert "% of |Z|" in und[ax][name], und
        if kind != "sine":
            # mass is always determined by a probe with more than one frequency in 3-20 Hz
            assert np.all(np.isfinite(fin.mass)), und
    if human == HEAVY_SOFT and band[0] >= 15:
        # physically undetermined: K is < 1 % of |Z| at 15-20 Hz on this arm
        for method in ("online", "iefd"):
            track = estimate(tr, method, **({"track": False} if method == "iefd" else {}))
            assert np.all(np.isnan(track.final.stiffness))
    if kind == "sine":
        # one frequency cannot separate K from M (both in Re Z): refused, not guessed
        for method in ("online", "iefd"):
            fin = estimate(tr, method, **({"track": False} if method == "iefd" else {})).final
            assert np.all(np.isnan(fin.stiffness) | np.isnan(fin.mass)), method
