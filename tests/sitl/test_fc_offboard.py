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
    return (copy.deepcopy(fc._sp), fc._wd.t_last, len(fc._wd._times), fc._att_thrust)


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
    wd = OffboardWatchdog(1.0)
    assert not wd.available(0.0) and wd.lost(0.0)
    wd.on_setpoint(0.0)
    assert not wd.available(0.1)            # one setpoint is not a stream
    wd.on_setpoint(0.4)
    assert wd.available(0.5) and not wd.lost(1.4)
    assert not wd.available(1.45)           # older one fell out of the 1 s window
    assert wd.lost(1.41)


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
