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
]
# not claimed: a single sine (K and M are then not separable; docs/impedance.md, open problems)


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
        # mass is always determined by a probe in 3-20 Hz
        assert np.all(np.isfinite(fin.mass)), und
    if human == HEAVY_SOFT and band[0] >= 15:
        # physically undetermined: K is < 1 % of |Z| at 15-20 Hz on this arm
        for method in ("online", "iefd"):
            track = estimate(tr, method, **({"track": False} if method == "iefd" else {}))
            assert np.all(np.isnan(track.final.stiffness))
