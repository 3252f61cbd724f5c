"""The controllers' compiled kernels agree with the same source run interpreted (``HGDO_NO_JIT=1``).

Per kernel call (seeded random inputs, repeated calls where the kernel carries state) to 1e-12
and to the bit, as ``tests/sitl/test_kernels.py`` does for the plant; and a 2 s closed-loop
in-process flight (``harness.engine``, paper scenario, both modes) to 1e-6 m. Run as
``python tests/companion/test_kernels.py OUT.pkl`` it writes the interpreted side.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.sitl.test_kernels import assert_bit_identical, assert_close, compiled_and_interpreted

SEED = 20261217
N_CALLS = 25
FLIGHT_S = 2.0


def _case_hgdo(rng: np.random.Generator) -> list:
    from companion.control.hgdo import hgdo_advance, hgdo_estimate
    xi, d, out = rng.standard_normal(3), np.zeros(3), []
    for _ in range(N_CALLS):
        x2 = rng.standard_normal(3)
        hgdo_estimate(xi, 18.0, *x2, d)
        hgdo_advance(xi, 0.82, 0.18, 90.6, *x2, *rng.standard_normal(3))
        out += [d.copy(), xi.copy()]
    return out


def _frac():
    from companion.control.fractional import FractionalIntegral
    return FractionalIntegral(0.6, 2e-3, 3, 1e-3, 300.0, 4, 150.0)


def _case_fractional(rng: np.random.Generator) -> list:
    from companion.control.fractional import fractional_step
    f, out = _frac(), []
    i, d = np.zeros(3), np.zeros(3)
    for _ in range(N_CALLS):
        fractional_step(rng.standard_normal(3), f.ys, f.mem, f.af, f.bf, f._K, f._alp, 1.0 / f.h, i, d)
        out += [i.copy(), d.copy(), f.ys.copy(), f.mem.copy()]
    return out


def _case_rbf(rng: np.random.Generator) -> list:
    from companion.control.rbf import RBFLayer, pairwise_sum, rbf_chi_sq
    out = []
    for spread in (0.0, 10.0):
        r = RBFLayer(40, 4.0, 0.3, spread)
        for _ in range(N_CALLS):
            so, so2 = float(rng.normal(0, 5)), float(rng.uniform(0, 60))
            out.append(rbf_chi_sq(so, so2, r.params, r.cj, r.cj2, r.work))
    for n in (3, 8, 40, 131, 300):
        out.append(pairwise_sum(rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)))
    return out


def _law_state(rng: np.random.Generator):
    from companion.control.rbf import RBFLayer
    f, r = _frac(), RBFLayer(40, 4.0, 0.0, 10.0 * rng.integers(0, 2))
    return f, r, np.array([f._K, f._alp, 1.0 / f.h]), rng.standard_normal(3), np.zeros(3)


def _case_afsmc(rng: np.random.Generator) -> list:
    from companion.control.afsmc import afsmc_applied, afsmc_attitude_law, afsmc_position_law
    out = []
    for variant in range(6):      # flags (fractional, HGDO, NN, error input, literal) in several mixes
        flags = [float(b) for b in rng.integers(0, 2, 5)] if variant else [1.0, 1.0, 1.0, 0.0, 0.0]
        g1 = np.array([0.8, 6.0, 3.0, 2.0, *flags, 2.0, 9.81, 0.1, 0.1, 0.2, 0.999, 0.002, 2.0])
        g2 = np.array([6.0, 2.0, 1.5, *flags, 0.02, 0.02, 0.04, 0.0, 0.0, 0.5, 0.3, 0.3, 0.2, 0.998, 0.002, 2.0])
        (f1, r1, fc1, xi1, d1), (f2, r2, fc2, xi2, d2) = _law_state(rng), _law_state(rng)
        b1 = b2 = 0.1
        o1, o2 = np.zeros(10), np.zeros(13)
        for _ in range(N_CALLS):
            p, v = tuple(rng.standard_normal(3)), tuple(rng.standard_normal(3))
            b1 = afsmc_position_law(p, v, *rng.standard_normal((3, 3)), g1, b1, f1.ys, f1.mem, f1.af, f1.bf, fc1,
                                    xi1, 18.0, d1, r1.params, r1.cj, r1.cj2, r1.work, o1)
            eta = [tuple(rng.standard_normal(3) * 0.5) for _ in range(5)]
            b2 = afsmc_attitude_law(*eta, g2, b2, f2.ys, f2.mem, f2.af, f2.bf, fc2, xi2, 18.0, d2, r2.params,
                                    r2.cj, r2.cj2, r2.work, o2)
            afsmc_applied(v, eta[1], (0.1, 0.0, 0.99), 19.0, tuple(rng.standard_normal(3)), bool(rng.integers(0, 2)),
                          2.0, 9.81, (0.02, 0.02, 0.04), o2[10:13], xi1, np.array([0.9, 0.1, 50.0]),
                          xi2, np.array([0.8, 0.2, 100.0]))
            out += [b1, b2, o1.copy(), o2.copy(), xi1.copy(), xi2.copy(), f1.mem.copy(), f2.mem.copy()]
    return out


def _case_afsmc_state_input(rng: np.random.Generator) -> list:
    """Eq. 32's state input many times: its squares must be CPython's ``x ** 2`` (libm pow), not x·x."""
    from companion.control.afsmc import afsmc_position_law
    g1 = np.array([0.8, 6.0, 3.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 9.81, 0.1, 0.1, 0.2, 0.999, 0.002, 2.0])
    f, r, fc, xi, d = _law_state(rng)
    o, out = np.zeros(10), []
    for _ in range(40 * N_CALLS):
        p = tuple(rng.standard_normal(3) * 10.0 ** rng.uniform(-2, 1, 3))
        v = tuple(rng.standard_normal(3) * 10.0 ** rng.uniform(-2, 1, 3))
        afsmc_position_law(p, v, *np.zeros((3, 3)), g1, 0.0, f.ys, f.mem, f.af, f.bf, fc, xi, 18.0, d,
                           r.params, r.cj, r.cj2, r.work, o)
        out.append(o[9])
    return out


def _case_baselines(rng: np.random.Generator) -> list:
    from companion.control.nftsmc import nftsmc_accel, nftsmc_attitude_law, nftsmc_position_law
    from companion.control.rfbl import rfbl_attitude_law, rfbl_position_law
    gn1 = np.array([1.5, 2.0, 1.8, 1.4, 3.0, 4.0, 1.0, 2.0, 2.0, 9.81, 0.1, 0.1, 0.2])
    gn2 = np.array([1.5, 2.0, 1.8, 1.4, 3.0, 1.0, 2.0, 0.02, 0.02, 0.04, 0.0, 0.0, 0.5, 0.3, 0.3, 0.2])
    gr1 = np.array([4.0, 3.0, 4 / 3, 1.0, 1.5, 2.0, 2.0, 9.81, 0.1, 0.1, 0.2])
    gr2 = np.array([40.0, 12.0, 40 / 12, 5.0, 2.0, 0.02, 0.02, 0.04, 0.0, 0.0, 0.5, 0.3, 0.3, 0.2])
    o, out = np.zeros(6), []
    for _ in range(N_CALLS):
        e, ed = rng.standard_normal(2)
        out.append(nftsmc_accel(float(e), float(ed), 1.5, 2.0, 1.8, 1.4, 3.0, 1.0, 2.0))
        p, v = tuple(rng.standard_normal(3)), tuple(rng.standard_normal(3))
        ref = rng.standard_normal((3, 3))
        eta = [tuple(rng.standard_normal(3) * 2.0) for _ in range(5)]
        for law, args, g in ((nftsmc_position_law, (p, v, *ref), gn1), (nftsmc_attitude_law, eta, gn2),
                             (rfbl_position_law, (p, v, *ref), gr1), (rfbl_attitude_law, eta, gr2)):
            law(*args, g, o)
            out.append(o.copy())
    return out


def _case_command_filter(rng: np.random.Generator) -> list:
    from companion.control.command_filter import CommandFilter, command_filter_step
    cf, acc, out = CommandFilter(30.0, 0.9, 2e-3, 3, wrap=(False, False, True)), np.zeros(3), []
    for _ in range(N_CALLS):
        command_filter_step(cf.x, cf.v, rng.uniform(-4, 4, 3), cf._m, cf._w2, cf._2zw, cf._wrap, acc)
        out += [cf.x.copy(), cf.v.copy(), acc.copy()]
    return out


def _case_cascade(rng: np.random.Generator) -> list:
    """The cascade's kernels (eqs. 49–51, the CPython hypot, Euler kinematics) on random inputs."""
    from companion.control.base import body_rates_from_euler_rates, euler_rates_from_body_rates, wrap_pi
    from companion.control.cascade import py_hypot, thrust_attitude_from_force, tilt_limit
    from companion.control.cascade_controller import quat_from_euler_zyx
    out = []
    for _ in range(4 * N_CALLS):
        ux, uy, uz = (rng.standard_normal(3) * 10.0 ** rng.uniform(-3, 2, 3)).tolist()
        a, b, c, d, e = rng.uniform(-3.5, 3.5, 5).tolist()
        out += [tilt_limit(ux, uy, uz, 0.7, 0.98), thrust_attitude_from_force(ux, uy, abs(uz), a),
                wrap_pi(a * 3.0), euler_rates_from_body_rates(a, b, c, d, e),
                body_rates_from_euler_rates(a, b, c, d, e), quat_from_euler_zyx(a, b, c)]
    xy = rng.standard_normal((2, 4000)) * 10.0 ** rng.uniform(-6, 6, (2, 4000))   # libm's hypot differs in ~0.2 %
    return out + [py_hypot(x, y) for x, y in xy.T.tolist()]


def _case_controller_steps(rng: np.random.Generator) -> list:
    """Whole steps (``control.step.cascade_step``) of every built-in controller, both modes, on a
    synthetic spiral flight with a landed stretch: commands and every internal."""
    import dataclasses
    from companion.bench_control import _flight
    from companion.control.registry import builtin_names, spec
    out = []
    for name in builtin_names():
        for mode in spec(name).modes:
            ctrl, states = _flight(name, mode, 4 * N_CALLS, "paper", "paper")
            for i, (t, s, r) in enumerate(states):
                res = ctrl.step(t, dataclasses.replace(s, landed=i < 10), r)
                cmd = res.command
                out += [cmd.thrust, cmd.torque if mode == "actuator" else (cmd.q_d, cmd.rate_ff)]
                out += [res.internals[k] for k in res.internals]
    return out


CASES = {"hgdo": _case_hgdo, "fractional": _case_fractional, "rbf": _case_rbf, "afsmc": _case_afsmc,
         "afsmc_state_input": _case_afsmc_state_input,
         "baselines": _case_baselines, "command_filter": _case_command_filter, "cascade": _case_cascade,
         "controller_steps": _case_controller_steps}


def _flights() -> dict:
    """Truth metrics of 2 s in-process flights, paper scenario, actuator and attitude mode."""
    from harness.engine import fly_in_process
    return {mode: fly_in_process("paper", None, mode, duration=FLIGHT_S).truth for mode in ("actuator", "attitude")}


def run_cases(flights: bool) -> dict:
    from mavlink_defs import jit
    res: dict = {"compiled": jit.COMPILED}
    for i, (name, case) in enumerate(CASES.items()):
        res[name] = case(np.random.default_rng([SEED, i]))
    if flights:
        res["flights"] = _flights()
    return res


@pytest.fixture(scope="module")
def both(tmp_path_factory) -> tuple[dict, dict]:
    return compiled_and_interpreted(lambda: run_cases(True), Path(__file__), tmp_path_factory.mktemp("kernels"))


def test_subprocess_really_ran_interpreted(both):
    assert both[0]["compiled"] is True and both[1]["compiled"] is False


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_kernel_calls_agree_with_interpreted(both, case):
    assert_close(both[0][case], both[1][case], case)


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_kernel_calls_are_bit_identical(both, case):
    assert_bit_identical(both[0][case], both[1][case], case)


@pytest.mark.parametrize("mode", ["actuator", "attitude"])
def test_closed_loop_flight_agrees_compiled_and_interpreted(both, mode):
    # GIVEN a 2 s lockstep flight in process (SITL plant + FC + companion controller) WHEN it is
    # flown compiled and interpreted THEN the truth errors agree to 1e-6 m (per axis rmse, max)
    a, b = both[0]["flights"][mode], both[1]["flights"][mode]
    for ax in ("x", "y", "z"):
        for k in ("rmse", "max"):
            assert abs(a[ax][k] - b[ax][k]) <= 1e-6, f"{mode} {ax} {k}: {a[ax][k]} vs {b[ax][k]}"
    assert a["x"]["rmse"] > 0.0        # the flight moved (not an empty comparison)


if __name__ == "__main__":
    with open(sys.argv[1], "wb") as f:
        pickle.dump(run_cases(True), f)
