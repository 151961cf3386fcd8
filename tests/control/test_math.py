"""Quaternion / 3x3 helpers (cocarry.core.quat, public as cocarry.geometry) vs scipy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cocarry import geometry as g


def _xyzw_to_wxyz(q):
    return np.r_[q[3], q[:3]]


def test_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(5)
    for _ in range(50):
        ra, rb = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        qa, qb = _xyzw_to_wxyz(ra.as_quat()), _xyzw_to_wxyz(rb.as_quat())
        np.testing.assert_allclose(g.quat_to_mat(qa), ra.as_matrix(), atol=1e-12)
        qab = g.quat_mul(qa, qb)
        ref = _xyzw_to_wxyz((ra * rb).as_quat())
        np.testing.assert_allclose(qab * np.sign(qab[0] * ref[0]), ref, atol=1e-12)
        np.testing.assert_allclose(g.quat_to_rotvec(qa), ra.as_rotvec(), atol=1e-9)
        rv = ra.as_rotvec()
        q = g.rotvec_to_quat(rv)
        np.testing.assert_allclose(g.quat_to_mat(q), ra.as_matrix(), atol=1e-12)
        qm = g.mat_to_quat(ra.as_matrix())
        np.testing.assert_allclose(qm * np.sign(qm @ qa), qa, atol=1e-12)      # q ~ -q
    np.testing.assert_allclose(g.rotvec_to_quat([0.0, 0.0, 0.0]), [1, 0, 0, 0])


def test_solve3_matches_numpy_and_handles_singular_systems():
    from cocarry.core.admittance import _solve3

    rng = np.random.default_rng(1)
    for _ in range(50):
        A, b = rng.normal(size=(3, 3)), rng.normal(size=3)
        np.testing.assert_allclose(_solve3(*A.ravel(), *b), np.linalg.solve(A, b),
                                   rtol=1e-9, atol=1e-12)
    S = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]])
    b = np.array([1.0, 2.0, 1.0])
    np.testing.assert_allclose(_solve3(*S.ravel(), *b), np.linalg.lstsq(S, b, rcond=None)[0])
