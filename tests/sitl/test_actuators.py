"""ESC encoding, motor response (exact lag, mean ω² over the step), battery sag, chain, ideal actuators.

The allocation (layout, desaturation priority) is the FC's: ``tests/sitl/test_allocation.py``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_defs.vehicle import load_vehicle
import dataclasses

from sitl.actuators import BatteryModel, EscMotorChain, EscOutput, IdealActuators, MotorModel

VEH = load_vehicle("delivery")


def esc(protocol="pwm"):
    e = VEH.esc
    return EscOutput(protocol=protocol, pwm_min_us=e.pwm_min_us, pwm_max_us=e.pwm_max_us,
                     spin_min=e.spin_min, thrust_curve=e.thrust_curve)


def test_esc_pwm_range_quantisation_and_spin_min():
    e = esc()
    assert e.encode(0.3, False) == 1000                                   # disarmed
    assert e.encode(0.0, True) == 1100                                    # armed idle: spin-min 0.1
    assert e.encode(1.0, True) == 2000
    vals = [e.encode(u, True) for u in np.linspace(0, 1, 1001)]
    assert all(isinstance(v, int) for v in vals) and vals == sorted(vals)
    assert e.decode(1000) == -1.0                                         # stop
    assert e.decode(1550) == pytest.approx(0.55)


def test_esc_dshot600_is_11_bit():
    e = esc("dshot600")
    assert e.encode(0.5, False) == 0
    assert e.encode(0.0, True) == 48 + round(1999 * 0.1)
    assert e.encode(1.0, True) == 2047
    assert e.decode(0) == -1.0 and e.decode(2047) == 1.0
    assert e.pwm_equivalent(2047) == 2000 and e.pwm_equivalent(0) == 1000


@pytest.mark.parametrize("fac", [0.0, 0.3, 1.0])
def test_thrust_curve_compensation_linearises_thrust(fac):
    # FC-side THR_MDL_FAC inverse ∘ motor thrust curve = identity (within 1 µs quantisation)
    e = EscOutput(protocol="pwm", pwm_min_us=1000, pwm_max_us=2000, spin_min=0.1, thrust_curve=fac)
    m = MotorModel([VEH.motor], [dataclasses.replace(VEH.esc, spin_min=0.1, thrust_curve=fac)], dt=1e-3)
    for u in np.linspace(0.0, 1.0, 21):
        w = m.speed_from_throttle(e.decode(e.encode(u, True)))
        frac = (w * w - 150.0 ** 2) / (1000.0 ** 2 - 150.0 ** 2)
        assert frac == pytest.approx(u, abs=4e-3)       # 1 µs of 900 µs, times the curve slope ≤ 2


def motor(**kw):
    return MotorModel([dataclasses.replace(VEH.motor, **kw)] * 4, [VEH.esc] * 4, dt=1e-3)


def test_motor_step_time_constants_up_and_down():
    mo = motor()
    mo.omega = [200.0] * 4
    mo.target = [800.0] * 4
    n_up = int(round(VEH.motor.tau_up_s / 1e-3))
    for _ in range(n_up):
        mo.step(12.6)
    assert (mo.omega[0] - 200.0) / 600.0 == pytest.approx(1 - math.exp(-1), abs=1e-9)  # exact discretisation
    mo.omega = [800.0] * 4
    mo.target = [200.0] * 4
    for _ in range(n_up):
        mo.step(12.6)
    frac_down = (800.0 - mo.omega[0]) / 600.0
    assert frac_down == pytest.approx(1 - math.exp(-VEH.motor.tau_up_s / VEH.motor.tau_down_s), abs=1e-9)
    assert frac_down < 1 - math.exp(-1)                                 # slower spinning down


@pytest.mark.parametrize("lag", ["speed", "thrust"])
def test_motor_mean_omega_squared_is_the_step_average(lag):
    # GIVEN a rotor speeding up from 300 to 900 rad/s over one 1 ms step (τ = 30 ms)
    # WHEN it steps THEN omega_sq_mean is the time average of ω² over the step (fine quadrature),
    # not the end-of-step ω² (that held value made each thrust change arrive h/2 early)
    mo = motor(lag=lag)
    mo.omega = [300.0] * 4
    mo.target = [900.0] * 4
    mo.step(12.6)
    tau, h = VEH.motor.tau_up_s, 1e-3
    s = np.linspace(0.0, h, 20001)
    if lag == "speed":
        w2 = (900.0 + (300.0 - 900.0) * np.exp(-s / tau)) ** 2
    else:
        w2 = 900.0 ** 2 + (300.0 ** 2 - 900.0 ** 2) * np.exp(-s / tau)
    mean = np.trapezoid(w2, s) / h
    assert mo.omega_sq_mean[0] == pytest.approx(mean, rel=1e-9)
    assert mo.omega[0] ** 2 == pytest.approx(w2[-1], rel=1e-9)
    assert abs(mo.omega[0] ** 2 - mean) > 1e-3 * mean          # the end value is measurably different


def test_motor_speed_capped_by_battery_voltage():
    mo = motor()
    mo.target = [1000.0] * 4
    for _ in range(1000):
        mo.step(11.0)
    assert mo.omega[0] == pytest.approx(VEH.motor.kv_rad_per_volt * 11.0, rel=1e-9)
    assert mo.capped


def battery():
    b = VEH.battery
    return BatteryModel(cells=b.cells, capacity_mah=b.capacity_mah, v_full_cell=b.v_full_cell,
                        v_empty_cell=b.v_empty_cell, internal_resistance=b.internal_resistance, soc0=1.0)


def test_battery_sag_and_state_of_charge():
    b = battery()
    assert b.voltage == pytest.approx(12.6)
    b.step(30.0, 1e-3)
    assert b.voltage == pytest.approx(b.v_oc - 30.0 * VEH.battery.internal_resistance, abs=1e-12)
    for _ in range(59999):          # 60 s at 30 A in all
        b.step(30.0, 1e-3)
    assert b.remaining == pytest.approx(1.0 - 30.0 * 60.0 / (5000 * 3.6), rel=1e-9)   # coulomb counting
    v_loaded = b.voltage
    b.step(0.0, 1e-3)
    assert b.voltage - v_loaded == pytest.approx(30.0 * 0.025, abs=1e-3)   # sag recovers when unloaded
    assert b.open_circuit(0.5) < b.open_circuit(0.9) < b.open_circuit(1.0)


def test_chain_esc_zero_order_hold_at_400_hz():
    ch = EscMotorChain(VEH, rotors_true=VEH.rotor, dt=1e-3)
    latched = 0
    last = None
    for n in range(1000):
        ch.update((0.2 + 0.005 * (n % 100),) * 4, True, n)   # input changes every step
        if ch.outputs != last:
            latched += 1
            last = ch.outputs
        ch.after_step(1e-3)
    assert latched == 400                                          # 400 Hz over 1 s


def test_chain_battery_sag_lowers_attainable_speed():
    ch = EscMotorChain(VEH, rotors_true=VEH.rotor, dt=1e-3)
    for n in range(500):
        ch.update((1.0,) * 4, True, n)
        ch.after_step(1e-3)
    v = ch.battery.voltage
    assert v < 12.6 - 0.5                                           # heavy current sags the pack
    assert ch.motor.capped and ch.saturated
    assert max(ch.rotor_omega) == pytest.approx(VEH.motor.kv_rad_per_volt * v, rel=1e-2)


def _old_ideal_speeds(T, tx, ty, tz, k, b, l):
    """The former ``rotor_speeds_from_wrench``: eqs. 2–5 ("+" layout, z up) inverted, clipped at 0."""
    A, R, P, Y = T / k, tx / (k * l), -ty / (k * l), -tz / b
    s13, s24 = 0.5 * (A - Y), 0.5 * (A + Y)
    s = (0.5 * (s13 - R), 0.5 * (s24 - P), 0.5 * (s13 + R), 0.5 * (s24 + P))
    return tuple(math.sqrt(max(x, 0.0)) for x in s)


def test_paper_ideal_actuators_match_the_former_eqs_2_to_5_formulas(rng):
    # GIVEN the paper vehicle (ideal actuators, "+" layout) and the FC's allocation of it
    # WHEN random normalised wrenches go through allocation → IdealActuators
    # THEN the applied wrench is the commanded one and the rotor speeds and gyroscopic momentum
    #      are those of the former hand-unrolled eqs. 2–5 code (the physics did not change)
    from sitl.fc.allocation import allocator_for_vehicle
    v = load_vehicle("paper")
    lim = v.limits
    al = allocator_for_vehicle(v)
    act = IdealActuators(rotors_true=v.rotor, thrust_max=lim.thrust_max, rotor_inertia=v.rotor_inertia)
    k, b, l = 9.56e-6, 1.14e-7, 0.2
    for _ in range(200):
        c = [*rng.uniform(-0.02, 0.02, 3), rng.uniform(0.05, 0.2)]
        act.update(al.allocate(c).u, True)
        T, tx, ty, tz = c[3] * lim.thrust_max, *(np.multiply(c[:3], lim.torque_max))
        assert (act.thrust, act.tx, act.ty, act.tz) == pytest.approx((T, tx, ty, tz), rel=1e-12, abs=1e-12)
        w = _old_ideal_speeds(T, tx, ty, tz, k, b, l)
        assert act.rotor_omega == pytest.approx(w, rel=1e-9)
        assert act.h_rotor == pytest.approx(v.rotor_inertia * (-w[0] + w[1] - w[2] + w[3]), rel=1e-9, abs=1e-15)


def test_ideal_infeasible_yaw_clips_rotor_speed_at_zero():
    from sitl.fc.allocation import allocator_for_vehicle
    v = load_vehicle("paper")
    act = IdealActuators(rotors_true=v.rotor, thrust_max=v.limits.thrust_max, rotor_inertia=v.rotor_inertia)
    act.update(allocator_for_vehicle(v).allocate([0.0, 0.0, 1.8 / 200.0, 19.6 / 200.0]).u, True)
    assert min(act.rotor_omega) == 0.0 and all(math.isfinite(x) for x in act.rotor_omega)
    assert act.tz == pytest.approx(1.8, rel=1e-12)                 # the wrench is still applied as commanded
