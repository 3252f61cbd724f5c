"""RateControl: P/D/FF terms, anti-windup from saturation, integrator reset when landed."""

from __future__ import annotations

import math

import pytest

from sitl.fc.rate_control import RateControl


def make():
    rc = RateControl()
    rc.set_gains((0.15, 0.15, 1.0), (0.2, 0.2, 0.5), (0.003, 0.003, 0.0))
    rc.set_integrator_limit((0.3, 0.3, 0.3))
    return rc


def test_p_d_ff_terms():
    rc = make()
    rc.set_feed_forward_gain((0.1, 0.0, 0.0))
    tq = rc.update((0.0, 0.0, 0.0), (1.0, -2.0, 0.5), (10.0, 0.0, 0.0), 0.001, True)
    assert tq == pytest.approx((0.15 * 1 - 0.003 * 10 + 0.1 * 1, 0.15 * -2, 1.0 * 0.5))


def test_integrator_accumulates_and_is_limited():
    rc = make()
    for _ in range(1000):
        rc.update((0, 0, 0), (0.5, 0, 0), (0, 0, 0), 0.001, False)
    # 1 s of 0.5 rad/s error: 0.2·0.5·1 (attenuation factor 1 − (0.5/6.98)² ≈ 0.995)
    assert rc.status().integrator[0] == pytest.approx(0.1, rel=0.01)
    for _ in range(20000):
        rc.update((0, 0, 0), (2.0, 0, 0), (0, 0, 0), 0.001, False)
    assert rc.status().integrator[0] == pytest.approx(0.3)


def test_anti_windup_stops_integration_into_saturation():
    # GIVEN the output saturated positive on roll
    rc = make()
    rc.set_saturation_status((True, False, False), (False, False, False))
    # WHEN a positive error persists
    for _ in range(1000):
        rc.update((0, 0, 0), (1.0, 1.0, 0), (0, 0, 0), 0.001, False)
    i = rc.status().integrator
    # THEN the saturated axis does not wind up, the free axis does
    assert i[0] == 0.0 and i[1] > 0.15
    # and integrating out of saturation is still allowed
    for _ in range(100):
        rc.update((0, 0, 0), (-1.0, 0, 0), (0, 0, 0), 0.001, False)
    assert rc.status().integrator[0] < 0.0


def test_closed_loop_windup_recovers_faster_with_anti_windup():
    """A rate loop on J/τmax = 0.0115 s² saturating for 1 s: with anti-windup it overshoots less."""
    def run(aw: bool) -> float:
        rc = make()
        w, peak = 0.0, 0.0
        for k in range(3000):
            sp = 20.0 if k < 1000 else 0.0
            u = rc.update((w, 0, 0), (sp, 0, 0), (0, 0, 0), 0.001, False)[0]
            us = min(max(u, -0.2), 0.2)          # heavy saturation
            if aw:
                rc.set_saturation_status((u >= 0.2, False, False), (u <= -0.2, False, False))
            w += us / 0.0115 * 0.001
            if k > 1000:
                peak = max(peak, -w)
        return peak
    assert run(True) < run(False)


def test_integrator_reset_when_landed():
    rc = make()
    for _ in range(500):
        rc.update((0, 0, 0), (1.0, 1.0, 1.0), (0, 0, 0), 0.001, False)
    assert all(abs(x) > 0 for x in rc.status().integrator)
    rc.update((0, 0, 0), (1.0, 1.0, 1.0), (0, 0, 0), 0.001, True)
    assert rc.status().integrator == (0.0, 0.0, 0.0)


def test_non_finite_integration_ignored():
    rc = make()
    rc.update((0, 0, 0), (math.nan, 0, 0), (0, 0, 0), 0.001, False)
    assert rc.status().integrator == (0.0, 0.0, 0.0)
