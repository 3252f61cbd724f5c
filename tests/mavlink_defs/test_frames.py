"""Frame conversions: round trips, known rotations, q ≡ −q (seeded property loops)."""

import math

import numpy as np
from scipy.spatial.transform import Rotation

from mavlink_defs import frames as F


def _random_quats(rng, n=200):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_vector_maps_are_involutions(rng):
    v = rng.normal(size=(100, 3))
    assert np.allclose(F.ned_from_enu(F.enu_from_ned(v)), v)
    assert np.allclose(F.frd_from_flu(F.flu_from_frd(v)), v)


def test_known_world_vectors():
    # north in NED is +y in ENU; down is −z
    assert np.allclose(F.enu_from_ned([1, 0, 0]), [0, 1, 0])
    assert np.allclose(F.enu_from_ned([0, 1, 0]), [1, 0, 0])
    assert np.allclose(F.enu_from_ned([0, 0, 1]), [0, 0, -1])


def test_quaternion_conversion_round_trip(rng):
    for q in _random_quats(rng):
        back = F.q_ned_frd_from_enu_flu(F.q_enu_flu_from_ned_frd(q))
        assert F.quat_equal(back, q, atol=1e-12)


def test_quaternion_conversion_agrees_with_vector_maps(rng):
    # GIVEN an attitude on the wire and a body vector in FRD
    # WHEN both are converted to ENU/FLU
    # THEN rotating in either convention gives the same physical world vector
    for q in _random_quats(rng, 100):
        v_frd = rng.normal(size=3)
        w_ned = F.quat_rotate(q, v_frd)
        w_enu = F.quat_rotate(F.q_enu_flu_from_ned_frd(q), F.flu_from_frd(v_frd))
        assert np.allclose(F.enu_from_ned(w_ned), w_enu, atol=1e-12)


def test_known_attitudes():
    # level, nose north (NED identity) is yaw +90° in ENU
    assert np.allclose(F.euler_from_quat(F.q_enu_flu_from_ned_frd([1, 0, 0, 0])), [0, 0, math.pi / 2])
    # roll right 0.3 rad (FRD) is FLU roll +0.3; nose up 0.2 rad (FRD pitch +0.2) is FLU pitch −0.2
    # (FLU +y points left, so a positive FLU pitch lowers the nose); nose north is ENU yaw +π/2.
    e = F.euler_from_quat(F.q_enu_flu_from_ned_frd(F.quat_from_euler([0.3, 0.2, 0.0])))
    assert np.allclose(e, [0.3, -0.2, math.pi / 2], atol=1e-12)


def test_euler_round_trip_and_scipy(rng):
    for _ in range(200):
        rpy = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        q = F.quat_from_euler(rpy)
        assert np.allclose(F.euler_from_quat(q), rpy, atol=1e-9)
        r = Rotation.from_euler("ZYX", rpy[::-1])
        assert F.quat_equal(F.from_scipy(r.as_quat()), q, atol=1e-12)
        assert np.allclose(F.matrix_from_quat(q), r.as_matrix(), atol=1e-12)


def test_matrix_quaternion_round_trip_sign_canonical(rng):
    for q in _random_quats(rng):
        back = F.quat_from_matrix(F.matrix_from_quat(q))
        assert back[0] >= 0
        assert F.quat_equal(back, q, atol=1e-9)


def test_check_quaternion_rejects_bad_input():
    import pytest
    for bad in ([1, 0, 0], [math.nan, 0, 0, 1], [0, 0, 0, 0]):
        with pytest.raises(ValueError):
            F.check_quaternion(bad)
