"""Rotation-vector/quaternion conversions at the RTDE boundary, checked against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cocarry.robot.rtde_frames import (
    quat_angle,
    quat_slerp,
    quat_to_matrix,
    quat_to_rotvec,
    rotvec_to_quat,
    wrench_base_to_tcp,
)

RNG = np.random.default_rng(7)
ROTVECS = [np.zeros(3), np.array([1e-10, 0, 0]), np.array([0, np.pi, 0]),
           np.array([0, 0, np.pi - 1e-9])] + list(RNG.normal(size=(20, 3)))


def _scipy_quat(rotvec):
    x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


@pytest.mark.parametrize("rv", ROTVECS)
def test_rotvec_to_quat_matches_scipy(rv):
    q = rotvec_to_quat(rv)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    ref = _scipy_quat(rv)
    # the same rotation: q == ±ref
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
    np.testing.assert_allclose(quat_to_matrix(q), Rotation.from_rotvec(rv).as_matrix(),
                               atol=1e-12)


@pytest.mark.parametrize("rv", ROTVECS)
def test_round_trip_gives_same_rotation(rv):
    back = quat_to_rotvec(rotvec_to_quat(rv))
    assert np.linalg.norm(back) <= np.pi + 1e-12
    np.testing.assert_allclose(Rotation.from_rotvec(back).as_matrix(),
                               Rotation.from_rotvec(rv).as_matrix(), atol=1e-9)


def test_quat_angle_and_slerp():
    qa = rotvec_to_quat([0, 0, 0.3])
    qb = rotvec_to_quat([0, 0, 1.1])
    assert quat_angle(qa, qb) == pytest.approx(0.8)
    assert quat_angle(qa, -qb) == pytest.approx(0.8)  # sign does not matter
    assert quat_angle(qa, rotvec_to_quat([0, 0, 0.3 + 1e-10])) == pytest.approx(1e-10, rel=1e-4)
    mid = quat_slerp(qa, qb, 0.25)
    np.testing.assert_allclose(quat_to_rotvec(mid), [0, 0, 0.5], atol=1e-12)


def test_wrench_to_tcp_frame():
    # TCP rotated 90 deg about base z: base +x is TCP -y
    q = rotvec_to_quat([0, 0, np.pi / 2])
    w = wrench_base_to_tcp([1.0, 0, 0, 0, 0, 2.0], q)
    np.testing.assert_allclose(w, [0, -1, 0, 0, 0, 2.0], atol=1e-12)


def test_rotvec_near_pi_follows_the_reference():
    # tool pointing down: rotation of about pi about base y; both signs are the same rotation
    r_ref = np.array([0.0, -np.pi + 1e-3, 0.0])
    q = rotvec_to_quat(r_ref)
    plain = quat_to_rotvec(q)
    near = quat_to_rotvec(q, near=r_ref)
    np.testing.assert_allclose(near, r_ref, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(plain).as_matrix(),
                               Rotation.from_rotvec(near).as_matrix(), atol=1e-12)
    # far from pi, the reference changes nothing
    q2 = rotvec_to_quat([0.1, 0.2, 0.3])
    np.testing.assert_allclose(quat_to_rotvec(q2, near=[0, 0, -3]), [0.1, 0.2, 0.3], atol=1e-12)
