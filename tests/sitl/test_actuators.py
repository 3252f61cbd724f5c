"""Mixer (layout, desaturation priority), ESC encoding, motor response, battery sag, ideal inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_defs.vehicle import load_vehicle
from sitl.actuators import (BatteryModel, EscMotorChain, EscOutput, Mixer, MotorModel,
                            rotor_speeds_from_wrench)

VEH = load_vehicle("delivery")


def mixer():
    m = VEH.motor
    return Mixer(k=VEH.k_thrust, b=VEH.b_torque, arm=VEH.arm_length, omega_idle=m.omega_idle,
                 omega_max=m.omega_max, thrust_max=VEH.limits.thrust_max, torque_max=VEH.limits.torque_max)


def test_mixer_is_exact_inverse_without_saturation(rng):
    mx = mixer()
    for _ in range(100):
        c = (*rng.uniform(-0.1, 0.1, 3), rng.uniform(0.4, 0.6))
        u = mx.mix(*c)
        assert np.allclose(mx.wrench_from_u(u), c, atol=1e-12)
        assert not mx.saturated and mx.unallocated == (0.0, 0.0, 0.0, 0.0)


def test_mixer_layout_signs():
    # GIVEN "+" layout (rotor 1 right, 2 front, 3 left, 4 rear; 1, 3 counter-clockwise)
    mx = mixer()
    base = mx.mix(0.0, 0.0, 0.0, 0.5)
    u = mx.mix(0.1, 0.0, 0.0, 0.5)     # roll right-side-down: left rotor (3) up, right (1) down
    assert u[2] > base[2] and u[0] < base[0] and u[1] == base[1] and u[3] == base[3]
    u = mx.mix(0.0, 0.1, 0.0, 0.5)     # nose up: front (2) up, rear (4) down
    assert u[1] > base[1] and u[3] < base[3]
    u = mx.mix(0.0, 0.0, 0.1, 0.5)     # yaw clockwise from above: counter-clockwise rotors 1, 3 up
    assert u[0] > base[0] and u[2] > base[2] and u[1] < base[1]


def test_mixer_yaw_gives_way_first_roll_kept():
    # GIVEN high thrust, a roll demand that fits and a yaw demand that does not
    mx = mixer()
    u = mx.mix(0.3, 0.0, 1.0, 0.7)
    ach = mx.wrench_from_u(u)
    assert ach[0] == pytest.approx(0.3, abs=1e-9)       # roll fully allocated
    assert 0.0 <= ach[2] < 0.7                          # yaw reduced (1.0 demanded)
    assert mx.saturated and mx.unallocated[2] > 0.3
    assert abs(mx.unallocated[0]) < 1e-9
    assert all(0.0 <= x <= 1.0 for x in u)


def test_mixer_shifts_collective_to_keep_roll_at_full_thrust():
    # GIVEN full thrust + roll: motors would exceed 1 THEN thrust is reduced, roll kept
    mx = mixer()
    u = mx.mix(0.4, 0.0, 0.0, 0.95)
    ach = mx.wrench_from_u(u)
    assert ach[0] == pytest.approx(0.4, abs=1e-9)
    assert ach[3] < 0.95 and mx.unallocated[3] > 0.0
    assert max(u) == pytest.approx(1.0, abs=1e-9)


def test_mixer_never_raises_thrust_at_low_throttle():
    # PX4 airmode disabled: at low throttle roll is cut rather than thrust raised
    mx = mixer()
    u = mx.mix(0.8, 0.0, 0.0, 0.1)
    ach = mx.wrench_from_u(u)
    assert ach[3] <= 0.1 + 1e-9
    assert ach[0] < 0.8 and mx.unallocated[0] > 0.0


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
    m = MotorModel(omega_idle=150.0, omega_max=1000.0, tau_up=0.03, tau_down=0.045, kv=79.4,
                   spin_min=0.1, thrust_curve=fac, dt=1e-3)
    for u in np.linspace(0.0, 1.0, 21):
        w = m.speed_from_throttle(e.decode(e.encode(u, True)))
        frac = (w * w - 150.0 ** 2) / (1000.0 ** 2 - 150.0 ** 2)
        assert frac == pytest.approx(u, abs=4e-3)       # 1 µs of 900 µs, times the curve slope ≤ 2


def motor():
    m = VEH.motor
    return MotorModel(omega_idle=m.omega_idle, omega_max=m.omega_max, tau_up=m.tau_up_s,
                      tau_down=m.tau_down_s, kv=m.kv_rad_per_volt, spin_min=VEH.esc.spin_min,
                      thrust_curve=VEH.esc.thrust_curve, dt=1e-3)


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
    ch = EscMotorChain(VEH, k_true=VEH.k_thrust, b_true=VEH.b_torque, dt=1e-3)
    latched = 0
    last = None
    for n in range(1000):
        ch.update(0.0, 0.0, 0.0, 0.2 + 0.005 * (n % 100), True, n)   # input changes every step
        if ch.outputs != last:
            latched += 1
            last = ch.outputs
        ch.after_step(1e-3)
    assert latched == 400                                          # 400 Hz over 1 s


def test_chain_battery_sag_lowers_attainable_speed():
    ch = EscMotorChain(VEH, k_true=VEH.k_thrust, b_true=VEH.b_torque, dt=1e-3)
    for n in range(500):
        ch.update(0.0, 0.0, 0.0, 1.0, True, n)
        ch.after_step(1e-3)
    v = ch.battery.voltage
    assert v < 12.6 - 0.5                                           # heavy current sags the pack
    assert ch.motor.capped and ch.saturated
    assert max(ch.rotor_omega) == pytest.approx(VEH.motor.kv_rad_per_volt * v, rel=1e-2)


def test_ideal_inverse_of_eqs_2_to_5():
    k, b, l = 9.56e-6, 1.14e-7, 0.2
    w = (700.0, 720.0, 690.0, 710.0)
    s = [x * x for x in w]
    T = k * sum(s)
    tx, ty, tz = k * l * (s[2] - s[0]), k * l * (s[1] - s[3]), b * (s[0] + s[2] - s[1] - s[3])
    assert np.allclose(rotor_speeds_from_wrench(T, tx, ty, tz, k=k, b=b, arm=l), w, rtol=1e-9)
    # infeasible yaw: clipped at zero speed, never NaN
    r = rotor_speeds_from_wrench(19.6, 0.0, 0.0, 1.8, k=k, b=b, arm=l)
    assert min(r) == 0.0 and all(math.isfinite(x) for x in r)
