"""Offboard setpoints: validation (rejected without state change), type_mask semantics, watchdog."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from mavlink_defs.frames import quat_from_euler
from mavlink_defs.px4_modes import MainMode
from mavlink_defs.vehicle import load_vehicle
from sitl.fc import FlightController
from sitl.fc.offboard import OffboardWatchdog, parse_attitude_setpoint
from sitl.fc.testing import Harness, RigidBodyDouble

VEH = load_vehicle("delivery")
NAN, INF = math.nan, math.inf


def _state(fc):
    return (copy.deepcopy(fc._sp), fc._wd.t_last, fc._wd.count, fc._att_thrust)


@pytest.mark.parametrize("controls", [
    [NAN, 0, 0, 0.5], [0, INF, 0, 0.5], [0, 0, 0, NAN], [1.01, 0, 0, 0.5], [0, -1.5, 0, 0.5],
    [0, 0, 0, -0.01], [0, 0, 0, 1.01], [0, 0, 0], "abcd", None])
def test_invalid_actuator_setpoints_rejected_without_state_change(controls):
    fc = FlightController(VEH)
    assert fc.on_actuator_setpoint(1.0, [0.1, 0.1, 0.1, 0.5, 0, 0, 0, 0])
    before = _state(fc)
    assert fc.on_actuator_setpoint(1.1, controls) is False
    assert _state(fc) == before


@pytest.mark.parametrize("mask,q,rates,thrust", [
    (0, (NAN, 0, 0, 0), (0, 0, 0), 0.5),
    (0, (2.0, 0, 0, 0), (0, 0, 0), 0.5),            # |q| = 2
    (0, (0.0, 0, 0, 0), (0, 0, 0), 0.5),
    (0, (1, 0, 0, 0), (NAN, 0, 0), 0.5),            # roll rate used (bit 0 clear) but NaN
    (0, (1, 0, 0, 0), (0, 0, 0), 1.2),
    (0, (1, 0, 0, 0), (0, 0, 0), -0.1),
    (0, (1, 0, 0, 0), (0, 0, 0), NAN),
    (0b10000111, (1, 0, 0, 0), (0, 0, 0), 0.5),     # attitude and every rate ignored
])
def test_invalid_attitude_setpoints_rejected_without_state_change(mask, q, rates, thrust):
    fc = FlightController(VEH)
    assert fc.on_attitude_setpoint(1.0, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.4)
    before = _state(fc)
    assert fc.on_attitude_setpoint(1.1, mask, q, rates, thrust) is False
    assert _state(fc) == before


def test_ignored_fields_are_not_validated():
    # attitude ignored → the quaternion may be garbage; thrust ignored → thrust may be NaN
    sp = parse_attitude_setpoint(0.0, 0b10000000, (0, 0, 0, 0), (0.1, 0.2, 0.3), 0.5)
    assert sp is not None and sp.q is None and sp.rates == (0.1, 0.2, 0.3)
    sp = parse_attitude_setpoint(0.0, 0b01000111, (1, 0, 0, 0), (NAN, NAN, NAN), NAN)
    assert sp is not None and sp.thrust is None and sp.rates == (0, 0, 0)
    sp = parse_attitude_setpoint(0.0, 0b011, (1.05, 0, 0, 0), (NAN, NAN, 0.4), 0.3)
    assert sp.q == pytest.approx((1, 0, 0, 0)) and sp.rates == (0, 0, 0.4) and sp.rates_given == (False, False, True)


def test_watchdog_available_and_lost():
    # PX4 offboardCheck.cpp: available while now < t_last + COM_OF_LOSS_T; one setpoint is enough
    wd = OffboardWatchdog(1.0)
    assert not wd.available(0.0) and wd.lost(0.0)
    wd.on_setpoint(0.0)
    assert wd.available(0.0) and wd.available(0.999) and not wd.lost(1.0)
    assert not wd.available(1.0) and wd.lost(1.001)
    wd.on_setpoint(0.5)                     # binary-exact times: the boundary is tested exactly
    assert wd.available(1.25) and not wd.available(1.5)
    wd.loss_timeout = 0.25                  # COM_OF_LOSS_T changed in flight: read at each check
    assert wd.available(0.625) and not wd.available(0.75) and wd.lost(0.875)


def _offboard_flight(mask, q, rates, thrust, T=2.0, rate_sp_fn=None):
    fc = FlightController(VEH, initially_armed=True)
    h = Harness(fc, RigidBodyDouble(VEH, tau=0.03, p=(0, 0, -10), ground=False))
    h.stream = lambda t: fc.on_attitude_setpoint(t, mask, q, rates, thrust)
    h.run(0.2)
    assert h.command(176, 1, MainMode.OFFBOARD, 0).result == 0
    h.run(T)
    return h


def test_attitude_setpoint_tracked_in_closed_loop():
    q_sp = quat_from_euler([0.3, -0.2, 0.5])
    h = _offboard_flight(0b111, q_sp, (0, 0, 0), 0.55, T=3.0)
    from mavlink_defs.frames import quat_equal
    assert quat_equal(h.body.q, q_sp, atol=0.01)        # ~1° after 3 s (yaw integrator tail)
    q_t, rates_t, thr_t = h.fc.attitude_target
    np.testing.assert_allclose(q_t, q_sp, atol=1e-12)
    assert thr_t == 0.55 and h.last_u[3] == 0.55


def test_body_rate_setpoint_tracked_when_attitude_ignored():
    h = _offboard_flight(0b10000000, (0, 0, 0, 0), (0.0, 0.0, 0.8), 0.513, T=5.0)
    # 0.02 rad/s: the PI zero leaves a slow (≈ 0.6 /s) integrator tail after the step
    assert h.body.w[2] == pytest.approx(0.8, abs=0.02)
    assert abs(h.body.w[0]) < 0.01 and abs(h.body.w[1]) < 0.01


def test_rates_with_attitude_are_feed_forward():
    fc = FlightController(VEH, initially_armed=True)
    fc.update(0.0, 0.001, RigidBodyDouble(VEH, ground=False, p=(0, 0, -5)).estimate())
    for t in (0.01, 0.02, 0.03):
        fc.on_attitude_setpoint(t, 0, (1, 0, 0, 0), (0.0, 0.0, 0.5), 0.5)
    fc.handle_command(176, (1, MainMode.OFFBOARD, 0, 0, 0, 0, 0), 0.03)
    body = RigidBodyDouble(VEH, ground=False, p=(0, 0, -5))
    body.t = 0.031                  # a new sample: the FC's loops run on new estimate times only
    fc.update(0.031, 0.001, body.estimate())
    _, rate_sp, _ = fc.attitude_target
    assert rate_sp == pytest.approx((0.0, 0.0, 0.5))     # level and at the setpoint: only the ff remains


def test_thrust_ignored_keeps_previous_thrust():
    fc = FlightController(VEH)
    fc.on_attitude_setpoint(0.0, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.6)
    fc.on_attitude_setpoint(0.1, 0b01000111, (1, 0, 0, 0), (0, 0, 0), NAN)
    assert fc._att_thrust == 0.6


# ------------------------------------------------------------------ SET_POSITION_TARGET_LOCAL_NED
POS_ONLY = 0b100111111000       # PX4/MAVSDK set_position_ned: x, y, z and yaw used
VEL_ONLY = 0b100111000111       # set_velocity_ned: vx, vy, vz and yaw used
BODY_VEL = 0b010111000111       # set_velocity_body: vx, vy, vz and yaw rate used


def test_position_setpoint_masks_and_frames():
    from sitl.fc.offboard import parse_position_setpoint as pp
    sp = pp(0.0, 1, POS_ONLY, (1, 2, -3), (NAN,) * 3, (NAN,) * 3, 0.5, NAN)
    assert sp.pos == (1, 2, -3) and all(math.isnan(c) for c in sp.vel + sp.acc) and sp.yaw == 0.5
    assert math.isnan(sp.yaw_rate)
    sp = pp(0.0, 1, VEL_ONLY, (NAN,) * 3, (0.5, 0, -1), (NAN,) * 3, 0.0, NAN)
    assert all(math.isnan(c) for c in sp.pos) and sp.vel == (0.5, 0, -1)
    # BODY_NED: velocity turned by the current yaw (90°: body x → east), position meaningless
    sp = pp(0.0, 8, BODY_VEL, (NAN,) * 3, (1.0, 0.0, 0.0), (NAN,) * 3, NAN, 0.3, current_yaw=math.pi / 2)
    assert sp.vel == pytest.approx((0.0, 1.0, 0.0)) and sp.yaw_rate == 0.3 and math.isnan(sp.yaw)


@pytest.mark.parametrize("frame,mask,pos,vel,acc", [
    (1, 0b100111111111, (0, 0, 0), (0, 0, 0), (0, 0, 0)),        # nothing but yaw: PX4 "invalid"
    (1, POS_ONLY, (NAN, 0, 0), (0, 0, 0), (0, 0, 0)),            # a used component not finite
    (1, POS_ONLY, (INF, 0, 0), (0, 0, 0), (0, 0, 0)),
    (1, 0b111000111111 | 1 << 9, (0, 0, 0), (0, 0, 0), (0, 0, 1)),   # force set: PX4 refuses
    (8, BODY_VEL | 1 << 3, (0, 0, 0), (0, 0, 0), (0, 0, 0)),      # BODY_NED without a full velocity
    (6, POS_ONLY, (0, 0, 0), (0, 0, 0), (0, 0, 0)),               # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
])
def test_invalid_position_setpoints_rejected_without_state_change(frame, mask, pos, vel, acc):
    fc = FlightController(VEH)
    assert fc.on_position_setpoint(1.0, 1, POS_ONLY, (0, 0, -1), (0, 0, 0), (0, 0, 0), 0.0, 0.0)
    before = _state(fc)
    assert fc.on_position_setpoint(1.1, frame, mask, pos, vel, acc, 0.0, 0.0) is False
    assert _state(fc) == before


def _position_flight(mask, pos, vel, yaw, T, frame=1, yaw_rate=NAN):
    fc = FlightController(VEH, initially_armed=True)
    h = Harness(fc, RigidBodyDouble(VEH, tau=0.03, p=(0, 0, -10), ground=False))
    h.stream = lambda t: fc.on_position_setpoint(t, frame, mask, pos, vel, (NAN,) * 3, yaw, yaw_rate)
    h.run(0.05)
    assert h.command(176, 1, MainMode.OFFBOARD, 0).result == 0
    h.run(T)
    return h


def test_offboard_position_setpoint_reached_with_heading():
    h = _position_flight(POS_ONLY, (2.0, -1.0, -12.0), (NAN,) * 3, math.radians(90), T=10.0)
    # 5 cm: the P-PID position loop on a rigid-body double settles well inside that in 10 s
    np.testing.assert_allclose(h.body.p, (2.0, -1.0, -12.0), atol=0.05)
    from mavlink_defs.frames import quat_equal, quat_from_euler
    assert quat_equal(h.body.q, quat_from_euler([0, 0, math.radians(90)]), atol=0.02)


def test_offboard_velocity_setpoint_tracked():
    h = _position_flight(VEL_ONLY, (NAN,) * 3, (1.0, 0.0, -0.5), 0.0, T=6.0)
    # 5 cm/s: the velocity PID has settled after 6 s (integrator tail)
    np.testing.assert_allclose(h.body.v, (1.0, 0.0, -0.5), atol=0.05)
