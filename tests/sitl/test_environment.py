"""Paper disturbances (values, frames, δb as acceleration), steady wind + Dryden turbulence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_defs import frames
from sitl.environment import PaperDisturbance, WindModel, dryden_scales


def test_paper_disturbance_values_remark_10():
    d = PaperDisturbance(enabled=True, inertia=(1, 1, 1), torque_is_acceleration=False)
    t = 0.7
    assert d.force_enu(t) == pytest.approx((0.8 * math.sin(t), 0.2 * math.cos(t) + 0.4 * math.sin(t), 2.1))
    assert d.torque_flu(t) == pytest.approx((0.4 + 0.3 * math.sin(8 * t), 0.75, 1.8 + 0.35 * math.cos(40 * t)))
    v = d.ned_frd(t)
    assert np.allclose(v[0:3], frames.ned_from_enu(d.force_enu(t)))
    assert np.allclose(v[3:6], frames.frd_from_flu(d.torque_flu(t)))
    assert np.allclose(d.enu_flu(t), (*d.force_enu(t), *d.torque_flu(t)))


def test_torque_as_acceleration_uses_true_inertia():
    J = (0.0264, 0.0264, 0.048)
    d = PaperDisturbance(enabled=True, inertia=J, torque_is_acceleration=True)
    ref = PaperDisturbance(enabled=True, inertia=(1, 1, 1), torque_is_acceleration=False)
    assert np.allclose(d.torque_flu(1.3), np.multiply(J, ref.torque_flu(1.3)))
    assert d.force_enu(1.3) == ref.force_enu(1.3)           # δa stays in N


def test_disabled_disturbance_is_zero_and_scale_multiplies():
    assert PaperDisturbance(enabled=False, inertia=(1, 1, 1), torque_is_acceleration=False).ned_frd(2.0) == (0.0,) * 6
    a = PaperDisturbance(enabled=True, inertia=(1, 1, 1), torque_is_acceleration=False, scale=2.0)
    b = PaperDisturbance(enabled=True, inertia=(1, 1, 1), torque_is_acceleration=False)
    assert np.allclose(a.ned_frd(0.3), 2.0 * np.array(b.ned_frd(0.3)))


def wind(seed=3, sigma=0.3, steady=(1.0, 0.5, 0.0), turbulence="dryden"):
    return WindModel(steady_enu=steady, turbulence=turbulence, sigma_u=sigma, altitude=6.0,
                     min_airspeed=1.0, dt=1e-3, rng=np.random.default_rng(seed))


def test_steady_wind_is_converted_to_ned():
    w = wind(turbulence="none")
    assert w.ned == (0.5, 1.0, -0.0)
    for _ in range(10):
        assert w.step() == (0.5, 1.0, -0.0)


def test_dryden_scales_mil_f_8785c():
    lu, lv, lw, su, sv, sw = dryden_scales(6.0, 0.3)
    assert lw == pytest.approx(6.0)
    assert 30.0 < lu < 60.0                 # ≈ 43 m at 20 ft
    assert sw < su == sv


def test_dryden_turbulence_statistics():
    # GIVEN a long seeded run (2000 s of sim time at 100 Hz updates) THEN std ≈ σ per component
    w = wind(sigma=0.5, steady=(0.0, 0.0, 0.0))
    lu, lv, lw, su, sv, sw = w.scales
    n = 2_000_000
    g = np.empty((n // 10, 3))
    for i in range(n):
        w.step()
        if i % 10 == 0:
            g[i // 10] = w.gust_ned
    std = g.std(axis=0)
    # u and v are horizontal (calm: u north, v east); correlation time 43 s → ~50 independent
    # samples in 2000 s, so ±35 % on σ_u; w has τ = 6 s, ±15 %.
    assert std[0] == pytest.approx(su, rel=0.35)
    assert std[1] == pytest.approx(sv, rel=0.35)
    assert std[2] == pytest.approx(sw, rel=0.15)


def test_wind_is_deterministic_per_seed():
    a, b, c = wind(5), wind(5), wind(6)
    sa = [a.step() for _ in range(500)]
    assert sa == [b.step() for _ in range(500)]
    assert sa != [c.step() for _ in range(500)]
