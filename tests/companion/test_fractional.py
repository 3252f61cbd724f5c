"""D^(λ−1) recursive approximation vs full-memory Grünwald–Letnikov (eq. 29)."""

import numpy as np
import pytest

from companion.control.fractional import FractionalIntegral, grunwald_letnikov, oustaloup_zpk

H = 0.002
T = np.arange(0.0, 10.0, H)
SIGNALS = {"step": np.ones_like(T), "sin0.3": np.sin(0.3 * T), "sin1": np.sin(T), "sin5": np.sin(5 * T),
           "sin20": np.sin(20 * T), "ramp": T.copy()}


def _recursive(x, lam, **kw):
    f = FractionalIntegral(lam, H, n=1, **kw)
    out = np.array([f.step([v]) for v in x])
    return out[:, 0, 0], out[:, 1, 0]


@pytest.mark.parametrize("lam", [0.3, 0.5, 0.7])
@pytest.mark.parametrize("name", list(SIGNALS))
def test_recursive_matches_grunwald_letnikov(lam, name):
    x = SIGNALS[name]
    integ, _ = _recursive(x, lam)
    ref = grunwald_letnikov(x, -(1.0 - lam), H)
    rel = np.sqrt(np.mean((integ - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))
    # stated bound (fractional.py Notes): ≤ 3 % relative RMS up to 5 rad/s, ≤ 4 % at 20 rad/s
    # (GL itself is O(h): ≈ 0.7 % at 20 rad/s against a 4× finer grid)
    assert rel < (0.04 if name == "sin20" else 0.03)


def test_derivative_is_the_difference_of_the_integral():
    integ, deriv = _recursive(SIGNALS["sin1"], 0.5)
    assert deriv[0] == 0.0                                  # no switch-on kick
    assert np.allclose(deriv[1:], np.diff(integ) / H, atol=1e-9)


def test_d_lambda_of_sine_matches_grunwald_letnikov():
    # D^λ sin is the derivative of the filtered signal; against GL of order λ, after the start transient
    lam = 0.5
    _, deriv = _recursive(SIGNALS["sin1"], lam)
    ref = grunwald_letnikov(SIGNALS["sin1"], lam, H)
    sl = slice(int(1.0 / H), None)
    assert np.sqrt(np.mean((deriv[sl] - ref[sl]) ** 2)) < 0.03   # |D^0.5 sin| ≈ 1: 3 % absolute


def test_oustaloup_poles_interleave_zeros_for_an_integral():
    z, p, K = oustaloup_zpk(-0.5, 1e-2, 1e2, 3)
    assert np.all(p < z)                                      # integral: each pole below its zero
    assert K == pytest.approx(1e2 ** -0.5)


def test_low_pass_bounds_noise_gain():
    rng = np.random.default_rng(3)
    x = 0.015 * rng.standard_normal(T.size)
    _, d_raw = _recursive(x, 0.7, wh=100.0)
    _, d_lp = _recursive(x, 0.7, wh=100.0, w_lp=10.0)
    assert np.std(d_lp) < 0.1 * np.std(d_raw)                 # the point of w_lp (noisy sensors)
