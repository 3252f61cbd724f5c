"""RBF layer (eqs. 32–33): identical-centre collapse and the spread-centre variant."""

import math

import numpy as np
import pytest

from companion.control.rbf import RBFLayer


def _brute(layer, omega):
    d2 = np.sum((np.asarray(omega)[None, :] - layer.centres) ** 2, axis=1)
    chi = np.exp(-d2 / (2 * layer.width ** 2)) / (math.sqrt(2 * math.pi) * layer.width)
    return float(np.sum(chi ** 2))


def test_identical_centres_collapse_to_n_times_one_neuron():
    layer = RBFLayer(40, 4.0)
    om = np.linspace(-1, 1, 15)
    one = math.exp(-np.sum(om ** 2) / 32.0) / (math.sqrt(2 * math.pi) * 4.0)
    assert layer.chi_sq(om) == pytest.approx(40 * one ** 2, rel=1e-12)
    assert layer.chi_sq(om) == pytest.approx(_brute(layer, om), rel=1e-12)


def test_identical_layer_fades_as_the_vehicle_climbs():
    layer = RBFLayer(40, 4.0)
    low = np.zeros(15)
    high = np.zeros(15)
    high[2] = high[5] = 12.0              # z = z_d = 12 m after 30 s of the paper's spiral
    assert layer.chi_sq(high) < 1e-3 * layer.chi_sq(low)


def test_spread_layer_matches_brute_force():
    layer = RBFLayer(40, 4.0, spread=10.0)
    rng = np.random.default_rng(7)
    for _ in range(5):
        om = rng.normal(0, 3, 15)
        assert layer.chi_sq(om) == pytest.approx(_brute(layer, om), rel=1e-10)
    assert layer.chi_sq(np.full(15, 5.0)) > 10 * RBFLayer(40, 4.0).chi_sq(np.full(15, 5.0))
