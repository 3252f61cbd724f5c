"""The one-kernel controller step (``control.step.cascade_step``): its internals mapping and the
state it shares with the controller's objects (``cascade_controller`` module doc)."""

import pickle

import numpy as np
import pytest

from tests.companion.test_controllers import REF, _make, _state

POS = {"hgdo-nn-afsmc": ["s1", "d_hat1", "beta_hat1", "chi_sq1"], "rfbl": ["s1"], "nftsmc": ["s1"]}
ATT = {"hgdo-nn-afsmc": ["s2", "d_hat2", "beta_hat2", "chi_sq2"], "rfbl": ["s2"], "nftsmc": ["s2"]}
CASCADE = ["p_d", "e_p", "euler_d", "euler_d_filt", "e_eta", "u_tr"]


def _expected_keys(name: str, mode: str) -> list:
    """The order the former dict-building step produced: law, cascade, (attitude law), u_raw, u_sat, defaults."""
    keys = POS[name] + CASCADE + (ATT[name] if mode == "actuator" else []) + ["u_raw", "u_sat"]
    return keys + [k for k in ("beta_hat1", "beta_hat2", "s1", "s2", "d_hat1", "d_hat2") if k not in keys]


@pytest.mark.parametrize("name", list(POS))
@pytest.mark.parametrize("mode", ["actuator", "attitude"])
def test_internals_keep_their_order_types_and_values(name, mode):
    # GIVEN a controller WHEN it steps twice THEN the first step's internals keep their key order
    # (recordings write them in this order), scalar floats and (3,)/(4,) float64 arrays, and their
    # values: each step writes a new buffer
    c = _make(name, mode)
    ix = c.step(0.0, _state(), REF).internals
    assert list(ix) == _expected_keys(name, mode)
    before = {k: np.array(v, dtype=float) for k, v in ix.items()}
    c.step(c.h, _state(p=(2.0, 1.0, 0.5), t=c.h), REF)
    for k, v in ix.items():
        if k.startswith(("beta_hat", "chi_sq")):
            assert type(v) is float
        else:
            assert type(v) is np.ndarray and v.dtype == np.float64 and v.shape == ((4,) if k in ("u_raw", "u_sat") else (3,))
        np.testing.assert_array_equal(np.asarray(v, dtype=float), before[k])
    assert pickle.loads(pickle.dumps(ix)).keys() == dict(ix).keys()


@pytest.mark.parametrize("mode", ["actuator", "attitude"])
def test_command_is_the_saturated_output(mode):
    c = _make("rfbl", mode)
    res = c.step(0.0, _state(), REF)
    assert res.command.thrust == res.internals["u_sat"][0]
    if mode == "actuator":
        np.testing.assert_array_equal(res.command.torque, res.internals["u_sat"][1:])
    else:
        assert np.linalg.norm(res.command.q_d) == pytest.approx(1.0, abs=1e-12)


def test_objects_see_the_kernels_state():
    # GIVEN HGDO-NN-AFSMC WHEN the step kernel runs THEN its observers, adaptive gains and command
    # filter (views of the packed buffers) hold what the step reported
    c = _make("hgdo-nn-afsmc", "actuator")
    for k in range(5):
        ix = c.step(k * c.h, _state(p=(0.5 + 0.1 * k, -0.5, 0.0), t=k * c.h), REF).internals
    np.testing.assert_array_equal(c.hgdo1.d, ix["d_hat1"])
    np.testing.assert_array_equal(c.hgdo2.d, ix["d_hat2"])
    assert c.beta_hat1 == ix["beta_hat1"] and c.beta_hat2 == ix["beta_hat2"] and c.beta_hat1 > 0.0
    np.testing.assert_array_equal(c.cmd_filter.x, ix["euler_d_filt"])
    assert np.shares_memory(c.frac1.ys, c._X) and np.shares_memory(c.hgdo2.xi, c._X)
