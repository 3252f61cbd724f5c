"""The FC's control allocation on the pure allocator: effectiveness from rotor geometry, exact
inverse, PX4 sequential desaturation (yaw gives way first) for quad "+", quad x and hexacopter,
MC_AIRMODE, PX4's normalised mix of CA_ geometry, and the msg-139 limits derived from rotors."""

from __future__ import annotations

import numpy as np
import pytest

from mavlink_defs import geometry
from mavlink_defs.config import ConfigError
from mavlink_defs.vehicle import load_vehicle
from sitl.fc.allocation import ControlAllocator, allocator_for_vehicle

LAYOUTS = ["delivery", "delivery_x", "delivery_hex"]


@pytest.fixture(params=LAYOUTS)
def alloc(request) -> ControlAllocator:
    return allocator_for_vehicle(load_vehicle(request.param))


def test_effectiveness_of_the_plus_layout_is_eqs_2_to_5():
    # GIVEN the paper's "+" rotors  THEN  the speed effectiveness is eqs. 2–5 written in FRD
    v = load_vehicle("paper")
    k, b, l = 9.56e-6, 1.14e-7, 0.2
    S = geometry.speed_effectiveness(v.rotor)
    expected = np.array([[-k * l, 0, k * l, 0],        # τx = kl (s3 − s1)
                         [0, k * l, 0, -k * l],        # τy = kl (s2 − s4)
                         [b, -b, b, -b],               # τz = b (s1 + s3 − s2 − s4)
                         [k, k, k, k]])                # T = k Σ s
    assert np.allclose(S, expected, rtol=1e-12, atol=0.0)


def test_derived_limits_are_the_former_hand_written_ones():
    # the delivery vehicle's former [limits]: 4 k ω², l k ω², 2 b ω² at ω_max = 1000 rad/s
    lim = load_vehicle("delivery").limits
    assert lim.thrust_max == pytest.approx(38.24, rel=1e-12)
    assert lim.torque_max == pytest.approx((1.912, 1.912, 0.228), rel=1e-12)


def test_esc_motor_vehicle_rejects_hand_written_limits(tmp_path):
    src = (geometry.__file__.rsplit("/", 1)[0]) + "/data/vehicles/delivery.toml"
    p = tmp_path / "v.toml"
    p.write_text(open(src).read() + "\n[limits]\nthrust_max = 40.0\ntorque_max = [2.0, 2.0, 0.3]\n")
    with pytest.raises(ConfigError, match="derived from the rotors"):
        load_vehicle(p)


def test_unsaturated_allocation_is_the_exact_inverse(alloc, rng):
    # GIVEN small demands around hover  WHEN allocated  THEN  the FC's model makes exactly them
    for _ in range(100):
        c = [*rng.uniform(-0.05, 0.05, 3), rng.uniform(0.45, 0.6)]
        r = alloc.allocate(c)
        assert np.allclose(alloc.wrench(r.u), c, atol=1e-12)
        assert not r.saturated and r.unallocated == (0.0, 0.0, 0.0, 0.0)
        assert all(0.0 <= x <= 1.0 for x in r.u)


def test_layout_signs_plus():
    # GIVEN "+" (1 right, 2 front, 3 left, 4 rear; 1, 3 counter-clockwise)
    a = allocator_for_vehicle(load_vehicle("delivery"))
    base = a.allocate([0.0, 0.0, 0.0, 0.5]).u
    u = a.allocate([0.1, 0.0, 0.0, 0.5]).u      # roll right side down: left rotor (3) up, right (1) down
    assert u[2] > base[2] and u[0] < base[0] and u[1] == pytest.approx(base[1]) and u[3] == pytest.approx(base[3])
    u = a.allocate([0.0, 0.1, 0.0, 0.5]).u      # nose up: front (2) up, rear (4) down
    assert u[1] > base[1] and u[3] < base[3]
    u = a.allocate([0.0, 0.0, 0.1, 0.5]).u      # yaw clockwise from above: counter-clockwise rotors up
    assert u[0] > base[0] and u[2] > base[2] and u[1] < base[1]


def test_yaw_gives_way_first_roll_kept(alloc):
    # GIVEN high thrust, a roll demand that fits and a yaw demand that does not
    # WHEN allocated (MC_AIRMODE 0)  THEN  roll is fully kept, yaw is reduced, motors in range
    r = alloc.allocate([0.3, 0.0, 1.0, 0.7])
    ach = alloc.wrench(r.u)
    assert ach[0] == pytest.approx(0.3, abs=1e-9)
    assert 0.0 <= ach[2] < 0.7
    assert r.saturated and r.unallocated[2] > 0.3 and abs(r.unallocated[0]) < 1e-9
    assert all(0.0 <= x <= 1.0 for x in r.u)


def test_collective_shifts_down_to_keep_roll_at_full_thrust(alloc):
    # GIVEN full thrust + roll  THEN  thrust is reduced and roll kept (thrust gives way before roll)
    r = alloc.allocate([0.4, 0.0, 0.0, 0.95])
    ach = alloc.wrench(r.u)
    assert ach[0] == pytest.approx(0.4, abs=1e-9)
    assert ach[3] < 0.95 and r.unallocated[3] > 0.0
    assert max(r.u) == pytest.approx(1.0, abs=1e-9)


def test_airmode_disabled_never_raises_thrust_but_airmode_rp_does(alloc):
    # GIVEN low throttle and a large roll demand
    r0 = alloc.allocate([0.8, 0.0, 0.0, 0.1])
    ach0 = alloc.wrench(r0.u)
    assert ach0[3] <= 0.1 + 1e-9 and ach0[0] < 0.8             # MC_AIRMODE 0: roll is cut
    alloc.airmode = 1
    r1 = alloc.allocate([0.8, 0.0, 0.0, 0.1])
    ach1 = alloc.wrench(r1.u)
    assert ach1[3] > 0.1 and ach1[0] > ach0[0]                  # MC_AIRMODE 1: thrust raised for roll
    alloc.airmode = 0


def test_airmode_rpy_keeps_yaw_by_raising_thrust(alloc):
    # GIVEN zero throttle and a yaw demand: airmode 0 cannot yaw without thrust; airmode 2 can
    a0 = alloc.wrench(alloc.allocate([0.0, 0.0, 0.3, 0.0]).u)
    alloc.airmode = 2
    a2 = alloc.wrench(alloc.allocate([0.0, 0.0, 0.3, 0.0]).u)
    alloc.airmode = 0
    assert a2[2] > a0[2] + 0.1


def test_hex_keeps_roll_when_a_motor_output_is_clipped():
    # the hexacopter's six columns: an axis demand is spread over more motors than a quad's
    a = allocator_for_vehicle(load_vehicle("delivery_hex"))
    assert a.n == 6
    base = a.allocate([0.0, 0.0, 0.0, 0.5]).u
    u = a.allocate([0.2, 0.0, 0.0, 0.5]).u
    assert sum(1 for x, y in zip(u, base) if abs(x - y) > 1e-3) == 6      # roll uses all six rotors
    assert u[0] < base[0] and u[1] > base[1]                              # right rotor down, left up


def test_px4_normalized_mix_of_the_sihsim_quadx_airframe():
    # GIVEN CA_ROTOR* of 10040_sihsim_quadx  THEN  PX4's normalised mix: roll/pitch ±1/√2, yaw ±1, thrust 1
    v = load_vehicle("px4_sih")
    mix = geometry.px4_normalized_mix(geometry.ca_effectiveness(v.allocation.rotor))
    s = 1 / np.sqrt(2)
    expected = np.array([[-s, s, 1, 1], [s, -s, 1, 1], [s, s, -1, 1], [-s, -s, -1, 1]])
    assert np.allclose(mix, expected, atol=1e-9)
    # and SIH's own plant geometry normalises to the same mix (so the CA/plant difference is scale only)
    assert np.allclose(geometry.px4_normalized_mix(geometry.thrust_effectiveness(v.rotor)), expected, atol=1e-9)


def test_px4_sih_limits_are_what_unit_commands_make_on_sih():
    # roll 1 → u = ±1/√2 on all four rotors → L_ROLL T_MAX · 4/√2; yaw 1 → 4 Q_MAX; thrust 1 → 4 T_MAX
    lim = load_vehicle("px4_sih").limits
    assert lim.torque_max[0] == pytest.approx(0.2 * 9.56 * 4 / np.sqrt(2), rel=1e-9)
    assert lim.torque_max[2] == pytest.approx(4 * 0.114, rel=1e-9)
    assert lim.thrust_max == pytest.approx(4 * 9.56, rel=1e-9)
