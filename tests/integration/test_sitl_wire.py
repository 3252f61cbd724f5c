"""The SITL over loopback UDP, as a pymavlink client sees it (issue 2's wire tests)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import AutoSubMode, MainMode, modes_from_custom
from tests.integration.helpers import SitlProcess

pytestmark = pytest.mark.integration

OFFBOARD = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MainMode.OFFBOARD, 0)
IGNORE_RATES = 0b111


CALM = str(Path(__file__).resolve().parents[1] / "data" / "calm.toml")


@pytest.fixture
def sitl():
    s = SitlProcess(scenario="delivery")
    yield s
    s.close()


@pytest.fixture
def calm_sitl():
    """No disturbance, wind or noise: open-loop responses show only the commanded input."""
    s = SitlProcess(scenario=CALM)
    yield s
    s.close()


def _arm(s):
    ack = s.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED, ack


def _stream_attitude(s, thrust, seconds, q=(1.0, 0.0, 0.0, 0.0), rate_hz=50.0):
    """Send SET_ATTITUDE_TARGET at rate_hz for `seconds` of wall time, collecting telemetry."""
    msgs = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, list(q), 0, 0, 0, thrust)
        msgs += s.recv(1.0 / rate_hz)
    return msgs


def test_heartbeat_from_px4_autopilot_within_2s(sitl):
    t0 = time.monotonic()
    hb = sitl.wait_type("HEARTBEAT", 2.0)
    assert time.monotonic() - t0 < 2.0
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_arm_is_acknowledged_and_heartbeat_shows_armed(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    _arm(sitl)
    sitl.wait_type("HEARTBEAT", 2.0, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def test_offboard_refused_before_streaming_accepted_after(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    _arm(sitl)
    ack = sitl.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD)
    assert ack.result in (mav.MAV_RESULT_DENIED, mav.MAV_RESULT_TEMPORARILY_REJECTED), ack
    _stream_attitude(sitl, 0.0, 0.6)
    sitl.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, [1, 0, 0, 0], 0, 0, 0, 0.0)
    ack = sitl.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD)
    assert ack.result == mav.MAV_RESULT_ACCEPTED, ack
    sitl.wait_type("HEARTBEAT", 2.0, lambda m: modes_from_custom(m.custom_mode)[0] == MainMode.OFFBOARD)


def test_climbs_on_thrust_above_hover_in_attitude_mode(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    aq = sitl.wait_type("ATTITUDE_QUATERNION")
    q = [aq.q1, aq.q2, aq.q3, aq.q4]                      # hold the attitude it has on the pad
    _arm(sitl)
    _stream_attitude(sitl, 0.0, 0.6, q)
    assert sitl.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD).result == mav.MAV_RESULT_ACCEPTED
    z0 = sitl.wait_type("LOCAL_POSITION_NED").z
    msgs = _stream_attitude(sitl, 0.75, 2.0, q)
    z = [m.z for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    # thrust 0.75 of 38 N against ~21 N weight: ≥ 1 m up (NED z negative) in 2 s
    assert z[-1] < z0 - 1.0, (z0, z[-5:])


@pytest.mark.parametrize("axis,field", [(0, "rollspeed"), (1, "pitchspeed"), (2, "yawspeed")])
def test_positive_torque_rotates_positive_frd(calm_sitl, axis, field):
    sitl = calm_sitl
    # GIVEN the vehicle hovering-ish in offboard actuator mode (thrust near hover, free of the ground)
    sitl.wait_type("HEARTBEAT", 2.0)
    _arm(sitl)
    controls = [0.0] * 8
    controls[3] = 0.0
    end = time.monotonic() + 0.6
    while time.monotonic() < end:
        sitl.mav.set_actuator_control_target_send(0, 0, 1, 1, controls)
        sitl.recv(0.02)
    assert sitl.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD).result == mav.MAV_RESULT_ACCEPTED
    controls[3] = 0.62
    end = time.monotonic() + 1.0
    while time.monotonic() < end:        # lift off
        sitl.mav.set_actuator_control_target_send(0, 0, 1, 1, controls)
        sitl.recv(0.02)
    # WHEN a positive torque is commanded on one FRD axis
    controls[axis] = 0.3
    rates = []
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        sitl.mav.set_actuator_control_target_send(0, 0, 1, 1, controls)
        rates += [getattr(m, field) for m in sitl.recv(0.02) if m.get_type() == "ATTITUDE"]
    # THEN the body rate about that axis becomes clearly positive (FRD: roll right, nose up, yaw right)
    assert max(rates) > 0.2, rates[-10:]


def test_offboard_loss_failsafe_lands_within_timeout(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    _arm(sitl)
    _stream_attitude(sitl, 0.0, 0.6)
    assert sitl.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD).result == mav.MAV_RESULT_ACCEPTED
    _stream_attitude(sitl, 0.62, 1.5)                       # up and away from the ground
    t_stop = time.monotonic()
    # the FC announces the failsafe at once (STATUSTEXT, as PX4): within COM_OF_LOSS_T (1 s) + 0.3 s
    sitl.wait_type("STATUSTEXT", 3.0, lambda m: "failsafe" in m.text.lower())
    assert time.monotonic() - t_stop < 1.0 + 0.3
    sitl.wait_type("HEARTBEAT", 3.0, lambda m: modes_from_custom(m.custom_mode) == (MainMode.AUTO, AutoSubMode.LAND))
    # it lands and disarms
    sitl.wait_type("HEARTBEAT", 30.0, lambda m: not (m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED))
    es = sitl.wait_type("EXTENDED_SYS_STATE", 3.0)
    assert es.landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_set_message_interval_changes_measured_rate(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    ack = sitl.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, 1e6 / 100.0)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    sitl.recv(0.2)
    msgs = sitl.recv(2.0)
    t = [m.time_usec for m in msgs if m.get_type() == "ODOMETRY"]
    rate = (len(t) - 1) / ((t[-1] - t[0]) * 1e-6)
    assert 95 <= rate <= 105, rate            # FC-time rate: exact up to the 1 kHz physics grid
    ack = sitl.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, -1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    sitl.recv(0.2)
    assert not [m for m in sitl.recv(0.5) if m.get_type() == "ODOMETRY"]


def test_param_list_set_and_echo(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    sitl.mav.param_request_list_send(1, 1)
    first = sitl.wait_type("PARAM_VALUE", 2.0)
    n = first.param_count
    seen = {first.param_index: first}
    while len(seen) < n:
        m = sitl.wait_type("PARAM_VALUE", 2.0)
        assert m.param_count == n
        seen[m.param_index] = m
    assert sorted(seen) == list(range(n))
    names = {m.param_id for m in seen.values()}
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER"} <= names
    sitl.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 2.5, mav.MAV_PARAM_TYPE_REAL32)
    echo = sitl.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OF_LOSS_T")
    assert echo.param_value == pytest.approx(2.5)
    sitl.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
    assert sitl.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OF_LOSS_T").param_value == pytest.approx(2.5)


def test_unknown_command_unsupported_and_bad_input_survives(sitl):
    sitl.wait_type("HEARTBEAT", 2.0)
    ack = sitl.command(31999)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    sock, addr = sitl.client.port, next(iter(sitl.client.clients))
    rng = np.random.default_rng(7)
    for _ in range(300):                                  # random bytes, truncated and corrupted frames
        sock.sendto(rng.bytes(int(rng.integers(1, 300))), addr)
    good = sitl.mav.heartbeat_encode(18, 8, 0, 0, 0).pack(sitl.mav)
    sock.sendto(good[:-3], addr)
    sock.sendto(good[:-1] + bytes([good[-1] ^ 0xFF]), addr)
    # NaN / out-of-range setpoints, and commands for another system
    sitl.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, [math.nan, 0, 0, 0], 0, 0, 0, 0.5)
    sitl.mav.set_actuator_control_target_send(0, 0, 1, 1, [5.0, 0, 0, math.inf, 0, 0, 0, 0])
    sitl.mav.command_long_send(7, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    sitl.recv(0.5)
    # still alive, still disarmed, still answering
    hb = sitl.wait_type("HEARTBEAT", 2.0)
    assert not (hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert sitl.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
