"""Cascade (eqs. 49–51) and the command filter."""

import math

import numpy as np
import pytest

from companion.control.cascade import thrust_attitude_from_force, tilt_limit
from companion.control.command_filter import CommandFilter
from mavlink_defs.frames import matrix_from_quat, quat_from_euler


def test_cascade_inverts_eq8_for_random_attitudes():
    # GIVEN u_tr = R(ρ, χ, η) e3 · u1 (eq. 8) WHEN eqs. 49–51 are applied THEN (u1, ρ, χ) come back
    rng = np.random.default_rng(11)
    for _ in range(200):
        r, p, y = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi)
        u1 = rng.uniform(1, 50)
        U = matrix_from_quat(quat_from_euler([r, p, y])) @ np.array([0, 0, u1])
        t, rd, pd = thrust_attitude_from_force(*U, y)
        assert t == pytest.approx(u1, rel=1e-12)
        assert rd == pytest.approx(r, abs=1e-9) and pd == pytest.approx(p, abs=1e-9)


def test_tilt_limit_keeps_vertical_and_bounds_tilt():
    ux, uy, uz = tilt_limit(30.0, -40.0, 10.0, 0.5, 1.0)
    assert uz == 10.0
    assert math.atan2(math.hypot(ux, uy), uz) == pytest.approx(0.5)
    assert math.atan2(ux, -uy) == pytest.approx(math.atan2(30.0, 40.0))   # direction kept
    assert tilt_limit(1.0, 0.0, -5.0, 0.5, 2.0)[2] == 2.0                 # U_z > 0 enforced (eq. 51)


def test_arcsin_argument_is_clipped():
    t, rd, pd = thrust_attitude_from_force(0.0, -1e-300, 0.0, math.pi / 2)
    assert math.isfinite(rd) and math.isfinite(pd)


def test_command_filter_tracks_a_step_and_is_stable_at_large_wn_h():
    for wn, h in ((20.0, 0.002), (1000.0, 0.002)):
        f = CommandFilter(wn, 0.9, h)
        f.reset((0.0, 0.0, 0.0))
        for _ in range(int(2.0 / h)):
            x, v, a = f.step((0.3, -0.2, 3.0))
        assert x == pytest.approx([0.3, -0.2, 3.0], abs=1e-6)
        assert max(abs(q) for q in v) < 1e-5


def test_command_filter_unwraps_yaw():
    f = CommandFilter(20.0, 1.0, 0.01, wrap=(False, False, True))
    f.reset((0.0, 0.0, math.pi - 0.05))
    for _ in range(200):
        x, _, _ = f.step((0.0, 0.0, -math.pi + 0.05))
    assert x[2] == pytest.approx(math.pi + 0.05, abs=1e-4)      # went the short way round


def test_py_hypot_is_cpythons_math_hypot_to_the_bit():
    # GIVEN finite pairs over 16 decades, signed zeros, subnormals, inf and NaN WHEN the tilt limit's
    # kernel hypot runs THEN it equals CPython's math.hypot exactly (numba's libm hypot does not:
    # ~0.2 % of these differ in the last bit, which would change a flight's numbers)
    from companion.control.cascade import py_hypot
    rng = np.random.default_rng(20261217)
    a = (rng.standard_normal(20000) * 10.0 ** rng.uniform(-8, 8, 20000)).tolist()
    b = (rng.standard_normal(20000) * 10.0 ** rng.uniform(-8, 8, 20000)).tolist()
    special = [(0.0, -0.0), (3.0, 4.0), (1e-320, 3e-321), (5e-324, 0.0), (1e308, 1e308), (math.inf, 1.0),
               (1.0, -math.inf)]
    for x, y in list(zip(a, b)) + special:
        assert py_hypot(x, y) == math.hypot(x, y), (x, y)
    assert math.isnan(py_hypot(math.nan, 1.0))
