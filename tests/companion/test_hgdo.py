"""HGDO (eqs. 16–18): zero start, exact first-order response, applied-input feeding."""


import numpy as np
import pytest

from companion.control.hgdo import HGDO


def _run(eps, h, d, f, n, v0=(0.0, 0.0, 0.0)):
    # exact plant ẋ2 = f + d with constant f, d: x2 is linear in t, so the first-order hold is exact
    obs = HGDO(eps, h)
    v = np.array(v0, dtype=float)
    obs.reset(v)
    out = []
    for _ in range(n):
        out.append(obs.estimate(*v))
        obs.advance(*v, *f)
        v = v + h * (np.asarray(f) + np.asarray(d))
    out.append(obs.estimate(*v))
    return np.array(out)


def test_hgdo_estimate_starts_at_zero():
    obs = HGDO(0.01, 0.002)
    obs.reset((0.3, -1.0, 2.0))
    assert obs.estimate(0.3, -1.0, 2.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_hgdo_is_the_exact_first_order_response():
    # GIVEN a constant disturbance and known input WHEN observed THEN d̂_n = (1 − e^(−n h/ε)) d
    eps, h, n = 0.01, 0.002, 50
    d, f = (1.0, -0.5, 2.1), (0.3, 0.0, -9.81)
    dh = _run(eps, h, d, f, n, v0=(0.2, 0.1, -0.3))
    k = np.arange(n + 1)[:, None]
    expect = (1.0 - np.exp(-k * h / eps)) * np.asarray(d)
    assert np.max(np.abs(dh - expect)) < 1e-9   # exact up to rounding


def test_hgdo_unbiased_under_acceleration():
    # the ε̃ = h/(1−a) scaling (Notes): no bias proportional to ẋ2 at h/ε = 0.2
    dh = _run(0.01, 0.002, (0.0, 0.0, 0.0), (5.0, -3.0, 1.0), 200)
    assert np.max(np.abs(dh[-1])) < 1e-9


def test_hgdo_fed_applied_input_sees_saturation_as_no_disturbance():
    # GIVEN the plant receives a saturated input WHEN the observer is fed that same applied input
    # THEN it reports no disturbance (it would report the clipped part if fed the raw command)
    eps, h = 0.02, 0.002
    applied, raw = 2.0, 5.0
    ok = _run(eps, h, (0, 0, 0), (applied, 0, 0), 300)[-1][0]
    obs = HGDO(eps, h)
    obs.reset((0, 0, 0))
    v = 0.0
    for _ in range(300):
        obs.estimate(v, 0, 0)
        obs.advance(v, 0, 0, raw, 0, 0)
        v += h * applied
    wrong = obs.estimate(v, 0, 0)[0]
    assert abs(ok) < 1e-9
    assert wrong == pytest.approx(applied - raw, rel=1e-3)   # converged after 30 ε


def test_hgdo_rejects_bad_parameters():
    with pytest.raises(ValueError):
        HGDO(0.0, 0.002)
