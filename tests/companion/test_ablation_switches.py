"""Ablation switches of HGDO-NN-AFSMC (gains keys read at construction): each removes its term only."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from companion.config import load_gains
from companion.control import NominalModel, make_controller
from companion.types import Reference, State
from mavlink_defs.frames import quat_from_euler
from mavlink_defs.vehicle import load_vehicle

VEH = load_vehicle("paper")
BASE = load_gains("paper_as_printed").for_controller("hgdo-nn-afsmc")
REF = Reference(t=0.0, p=np.array([1.0, 0.0, 0.0]), v=np.array([0.0, 0.2, 0.4]), a=np.array([-0.04, 0, 0]), yaw=0.0)


def _state(k, h, p=(0.5, -0.5, 0.0)):
    eu = (0.2, 0.25, 0.2)
    return State(t=k * h, p=np.array(p, float), v=np.array([0.1 * k * h, 0.0, 0.0]), q=quat_from_euler(eu),
                 omega=np.zeros(3), euler=np.array(eu, float))


def _fly(name="hgdo-nn-afsmc", n=40, p=(0.5, -0.5, 0.0), ref=REF, **over):
    g = dataclasses.replace(BASE, **over)
    c = make_controller(name, NominalModel.from_vehicle(VEH), g, None, "actuator", 500.0, vehicle=VEH)
    c.reset(_state(0, c.h, p))
    out = [c.step(k * c.h, _state(k, c.h, p), ref) for k in range(n)]
    return out[-1], c


def test_minus_nn_zeroes_the_adaptive_term_only():
    full, _ = _fly()
    res, _ = _fly(use_nn=False)
    assert full.internals["chi_sq1"] > 0.1 and full.internals["beta_hat1"] > 0.0
    assert res.internals["chi_sq1"] == 0.0 and res.internals["beta_hat1"] == 0.0
    assert res.internals["chi_sq2"] == 0.0 and res.internals["beta_hat2"] == 0.0
    # the observer is untouched (its input differs only by the NN term's tiny share of the command)
    np.testing.assert_allclose(res.internals["d_hat1"], full.internals["d_hat1"], rtol=1e-6)


def test_minus_hgdo_zeroes_the_estimate_in_the_law():
    full, _ = _fly()
    res, _ = _fly(use_hgdo=False)
    assert np.abs(full.internals["d_hat1"]).max() > 1e-3
    assert not np.any(res.internals["d_hat1"]) and not np.any(res.internals["d_hat2"])
    assert not np.allclose(res.internals["u_raw"], full.internals["u_raw"])


def test_minus_fractional_gives_the_plain_surface():
    res, c = _fly(use_fractional=False)
    k = 39
    st = _state(k, c.h)
    e, ed = st.p - REF.p, st.v - REF.v
    np.testing.assert_allclose(res.internals["s1"], c.gains.v1 * e + ed, rtol=1e-12, atol=1e-12)
    full, _ = _fly()
    assert not np.allclose(full.internals["s1"], res.internals["s1"])


@pytest.mark.parametrize("key, name", [("literal", "hgdo-nn-afsmc-literal"),
                                       ("spread_centres", "hgdo-nn-afsmc-spread")])
def test_gains_key_equals_the_registry_variant(key, name):
    by_key, _ = _fly(**{key: True})
    by_name, _ = _fly(name)
    full, _ = _fly()
    np.testing.assert_array_equal(by_key.internals["u_raw"], by_name.internals["u_raw"])
    assert not np.array_equal(by_key.internals["u_raw"], full.internals["u_raw"])


def test_error_input_keeps_the_nn_alive_at_altitude():
    high = (1.0, 0.0, 30.0)          # on the trajectory, 30 m up: eq. 32's state input fades
    ref = dataclasses.replace(REF, p=np.array([1.0, 0.0, 30.2]))
    state_in, _ = _fly(p=high, ref=ref)
    err_in, _ = _fly(p=high, ref=ref, nn_input="error")
    assert state_in.internals["chi_sq1"] < 1e-12
    assert err_in.internals["chi_sq1"] > 1e-6
