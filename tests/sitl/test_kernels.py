"""The SITL's compiled kernels agree with the same source run interpreted (``HGDO_NO_JIT=1``).

Each case calls one kernel of ``sitl.plant``, ``sitl.actuators``, ``sitl.environment`` or
``sitl.sensors`` on seeded random inputs (several calls where the kernel carries state) and
collects every output and every array it updates. The interpreted figures come from this file
run as a script in a subprocess with ``HGDO_NO_JIT=1``; this process computes the compiled ones.
Run as ``python tests/sitl/test_kernels.py OUT.pkl`` it writes ``{"compiled": bool, case: outputs}``.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SEED = 20261216
N_CALLS = 20


def _rb_params(rng: np.random.Generator, n: int, dist: bool) -> np.ndarray:
    """Random positive constants of length ``n`` with a paper disturbance block at the end."""
    c = rng.uniform(0.05, 2.0, n)
    c[-6:] = (1.0 if dist else 0.0, rng.uniform(0, 5), rng.uniform(0.5, 2), *rng.uniform(0.01, 1, 3))
    return c


def _case_quat(rng: np.random.Generator) -> list:
    from sitl.plant.rigid_body import quat_deriv, quat_rk4, quat_step
    out = []
    for dist in (False, True):
        c = _rb_params(rng, 23, dist)
        c[16] = 9.80665
        for _ in range(N_CALLS):
            x = rng.standard_normal(13)
            x[6:10] /= np.linalg.norm(x[6:10])
            u = rng.standard_normal(8)
            t = float(rng.uniform(0, 10))
            out += [quat_deriv(t, x, u, c), quat_rk4(t, x, 1e-3, u, c)]
            x[2] = abs(x[2]) * (1 if rng.random() < 0.5 else -1)     # above and on/under the pad
            xn, og = quat_step(t, 1e-3, x, u, c, True, 0.8)
            out += [xn, og]
    return out


def _case_euler(rng: np.random.Generator) -> list:
    from sitl.plant.paper_model import euler_deriv, euler_rk4, euler_step
    out = []
    for dist, quad in ((False, 0.0), (True, 1.0)):
        c = _rb_params(rng, 24, dist)
        c[16], c[17] = quad, 9.80665
        for _ in range(N_CALLS):
            x = rng.standard_normal(12) * 0.5
            u = rng.standard_normal(8)
            t = float(rng.uniform(0, 10))
            out += [euler_deriv(t, x, u, c), euler_rk4(t, x, 1e-3, u, c)]
            xn, og = euler_step(t, 1e-3, x, u, c, True)
            out += [xn, og]
    return out


def _case_disturbance(rng: np.random.Generator) -> list:
    from sitl.environment.disturbances import paper_disturbance_enu_flu
    c = np.array([1.0, 0.3, 1.2, 0.02, 0.03, 0.04])
    return [paper_disturbance_enu_flu(float(t), c) for t in rng.uniform(-5, 50, N_CALLS)]


def _case_actuators(rng: np.random.Generator) -> list:
    from sitl.actuators.battery import battery_step, open_circuit_voltage
    from sitl.actuators.battery import _SHAPE
    from sitl.actuators.chain import electrical_power, rotor_wrench
    from sitl.actuators.motor import motor_step
    n = 4
    w, wsq, wm = rng.uniform(0, 900, n), np.zeros(n), np.zeros(n)
    coef = rng.uniform(0.01, 1.0, (n, 6))
    kv, on_sq = rng.uniform(40, 80, n), np.array([0.0, 1.0, 0.0, 1.0])
    S = rng.standard_normal((n, 4)) * 1e-5
    spins, alive = np.array([1.0, -1.0, 1.0, -1.0]), np.array([1.0, 1.0, 0.0, 1.0])
    bc = np.array([4.0, 3.3, 4.2, 0.02, 18000.0])
    out, soc, soc_oc, v_oc = [], 1.0, 1.0, 16.8
    for _ in range(N_CALLS):
        capped = motor_step(float(rng.uniform(10, 17)), rng.uniform(0, 1000, n), w, wsq, wm, kv, on_sq, coef)
        out += [capped, w.copy(), wsq.copy(), wm.copy()]
        out += [rotor_wrench(S, wsq, wm, spins, alive, 3e-5), electrical_power(rng.uniform(0, 1e-5, n), w)]
        soc, soc_oc, v_oc, v = battery_step(soc, soc_oc, v_oc, float(rng.uniform(0, 60)), 10.0, bc, _SHAPE)
        out += [soc, soc_oc, v_oc, v, open_circuit_voltage(float(rng.uniform(-0.1, 1.1)), bc, _SHAPE)]
    return out


def _case_sensors(rng: np.random.Generator) -> list:
    from sitl.sensors import white_estimate
    noise = rng.standard_normal(300)
    std = np.array([0.015, 0.02, 0.0035, 0.003, 0.05])
    out = []
    for k in range(N_CALLS):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        p, v, w, a = (tuple(rng.standard_normal(3)) for _ in range(4))
        out.append(white_estimate(p, v, tuple(q), w, a, noise, 15 * k, std))
    return out


def _case_esc_motor(rng: np.random.Generator) -> list:
    """ESC encode/decode, the motor speed curve, battery draw and a packed chain (``chain_update``,
    ``chain_after_step``) through latches, a motor failure and disarming."""
    from mavlink_defs.vehicle import load_vehicle
    from sitl.actuators.chain import EscMotorChain
    from sitl.actuators.esc import esc_decode, esc_encode, esc_throttle
    from sitl.actuators.motor import motor_speed
    out = []
    for c in (np.array([0.0, 1000.0, 2000.0, 0.08, 0.3]), np.array([1.0, 1000.0, 2000.0, 0.05, 0.0])):
        for x in rng.uniform(-0.2, 1.2, N_CALLS):
            v = esc_encode(float(x), True, c)
            out += [esc_throttle(float(x), c), v, esc_decode(float(v), c), esc_encode(float(x), False, c),
                    motor_speed(esc_decode(float(v), c), np.array([0.08, 120.0, 1000.0, 0.3]))]
    veh = load_vehicle("delivery")
    ch = EscMotorChain(veh, rotors_true=veh.rotor, dt=1e-3)
    for n in range(8 * N_CALLS):
        if n == 4 * N_CALLS:
            ch.fail_motor(2)
        ch.update(tuple(rng.uniform(0.0, 1.0, ch.n)), n < 7 * N_CALLS, n)
        ch.after_step(1e-3)
        out += [ch.X.copy(), ch.saturated, ch.outputs]
    return out


def _case_vehicle(rng: np.random.Generator) -> list:
    """Whole ``SimVehicle.step`` ticks (``vehicle.vehicle_tick``: ideal and esc_motor actuators,
    Euler and quaternion plants) with a hold, a non-finite command and a disarm, plus the test APIs."""
    from mavlink_defs.scenario import load_scenario
    from sitl.vehicle import SimVehicle
    out = []
    for name in ("paper", "delivery"):
        v = SimVehicle(load_scenario(name), rng=np.random.default_rng([SEED, 7]))
        for k in range(10 * N_CALLS):
            u = tuple(rng.uniform(0.3, 0.9, v.n_rotors))
            v.hold(N_CALLS <= k < 2 * N_CALLS)
            v.step((float("nan"),) + u[1:] if k == 3 * N_CALLS else u, k < 9 * N_CALLS)
            out += [v.plant.x.copy(), v.estimate().accel_frd, v.battery_voltage]
        v.step_wrench(20.0, (0.01, -0.02, 0.0))
        v.step_rotor_speeds([600.0] * v.n_rotors)
        out.append(v.plant.x.copy())
    return out


CASES = {"quat_plant": _case_quat, "euler_plant": _case_euler, "disturbance": _case_disturbance,
         "actuators": _case_actuators, "sensors": _case_sensors, "esc_motor": _case_esc_motor,
         "vehicle": _case_vehicle}


def run_cases() -> dict:
    """Every case's outputs (seeded), plus ``compiled``: the jit shim's state in this process."""
    from mavlink_defs import jit
    res: dict = {"compiled": jit.COMPILED}
    for i, (name, case) in enumerate(CASES.items()):
        res[name] = case(np.random.default_rng([SEED, i]))
    return res


def flat_numbers(xs) -> np.ndarray:
    """Every number in a nested list/tuple/array as one float64 vector (bools as 0/1)."""
    out: list[float] = []

    def walk(x) -> None:
        if isinstance(x, (list, tuple)):
            for y in x:
                walk(y)
        else:
            out.extend(np.asarray(x, dtype=float).ravel().tolist())
    walk(xs)
    return np.array(out)


def interpreted_in_subprocess(script: Path, tmp_path: Path) -> dict:
    """Run ``script OUT`` with ``HGDO_NO_JIT=1`` and load what it wrote."""
    out = tmp_path / "interp.pkl"
    env = dict(os.environ, HGDO_NO_JIT="1", PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, str(script), str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, f"interpreted run failed: {p.stderr[-2000:]}"
    with open(out, "rb") as f:
        return pickle.load(f)


def compiled_and_interpreted(run_cases, script: Path, tmp_path: Path) -> tuple[dict, dict]:
    """(``run_cases()`` here, compiled; the same from ``script`` in an ``HGDO_NO_JIT=1`` subprocess)."""
    from mavlink_defs import jit
    if not jit.COMPILED:
        pytest.skip("numba missing or HGDO_NO_JIT set: nothing compiled to compare")
    return run_cases(), interpreted_in_subprocess(script, tmp_path)


def assert_close(compiled, interpreted, case: str) -> None:
    """Every output agrees to 1e-12 relative to max(1, |x|) (outputs reach ~1e3: rotor speeds, N)."""
    a, b = flat_numbers(compiled), flat_numbers(interpreted)
    assert a.shape == b.shape and a.size > 0
    err = np.abs(a - b) / np.maximum(1.0, np.abs(b))
    assert float(err.max()) <= 1e-12, f"{case}: max relative difference {err.max():.3g}"


def assert_bit_identical(compiled, interpreted, case: str) -> None:
    """Numerics must not change with the compiler: same IEEE operations in the same order (no
    fastmath), libm for exp/sin/pow, so on one machine the outputs are equal to the bit."""
    a, b = flat_numbers(compiled), flat_numbers(interpreted)
    assert np.array_equal(a, b), f"{case}: {int(np.sum(a != b))} of {a.size} outputs differ"


@pytest.fixture(scope="module")
def both(tmp_path_factory) -> tuple[dict, dict]:
    return compiled_and_interpreted(run_cases, Path(__file__), tmp_path_factory.mktemp("kernels"))


def test_subprocess_really_ran_interpreted(both):
    assert both[0]["compiled"] is True and both[1]["compiled"] is False


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_kernel_calls_agree_with_interpreted(both, case):
    # GIVEN the same seeded inputs WHEN each kernel runs compiled and interpreted THEN they agree
    assert_close(both[0][case], both[1][case], case)


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_kernel_calls_are_bit_identical(both, case):
    assert_bit_identical(both[0][case], both[1][case], case)


if __name__ == "__main__":
    with open(sys.argv[1], "wb") as f:
        pickle.dump(run_cases(), f)
