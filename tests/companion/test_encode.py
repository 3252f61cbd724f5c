"""Wire encoding of the companion: frames and normalisation at the MAVLink boundary."""

import math

import numpy as np
import pytest

from companion.link.encode import actuator_setpoint, attitude_setpoint, state_from_odometry
from companion.types import AttitudeCommand, WrenchCommand
from mavlink_defs.frames import quat_from_euler, quat_equal, q_enu_flu_from_ned_frd
from mavlink_defs.mav import mav
from mavlink_defs.vehicle import load_vehicle

LIM = load_vehicle("delivery").limits
NAN21 = [math.nan] * 21


def _odo(q, v, child=mav.MAV_FRAME_LOCAL_NED):
    return mav.MAVLink_odometry_message(2_000_000, mav.MAV_FRAME_LOCAL_NED, child, 1.0, 2.0, -3.0, list(q),
                                        *v, 0.1, 0.2, 0.3, NAN21, NAN21, 0, 0, 100)


def test_odometry_becomes_enu_flu():
    q = quat_from_euler([0.0, 0.0, 0.0])            # nose north
    s = state_from_odometry(_odo(q, (1.0, 0.0, 0.0)), landed=True)
    assert s.t == 2.0 and s.landed
    assert np.allclose(s.p, [2.0, 1.0, 3.0])        # (E, N, U)
    assert np.allclose(s.v, [0.0, 1.0, 0.0])        # moving north
    assert np.allclose(s.omega, [0.1, -0.2, -0.3])  # FRD → FLU
    assert np.allclose(s.euler, [0.0, 0.0, math.pi / 2])


def test_body_frame_velocity_is_rotated_to_the_world():
    q = quat_from_euler([0.0, 0.0, math.pi / 2])    # nose east
    s = state_from_odometry(_odo(q, (1.0, 0.0, 0.0), child=mav.MAV_FRAME_BODY_FRD))
    assert np.allclose(s.v, [1.0, 0.0, 0.0], atol=1e-12)   # forward = east


def test_actuator_setpoint_normalises_and_flips_to_frd():
    cmd = WrenchCommand(thrust=LIM.thrust_max / 2, torque=np.array([0.5, 0.5, 0.1]))
    m = actuator_setpoint(cmd, LIM, 1234)
    assert m.time_usec == 1234 and m.group_mlx == 0
    c = m.controls
    assert c[3] == pytest.approx(0.5)
    assert c[0] == pytest.approx(0.5 / LIM.torque_max[0])
    assert c[1] == pytest.approx(-0.5 / LIM.torque_max[1])      # FLU +y torque is FRD −y
    assert c[2] == pytest.approx(-0.1 / LIM.torque_max[2])      # FLU +z (CCW) is FRD −z
    big = actuator_setpoint(WrenchCommand(1e9, np.array([1e9, -1e9, 0.0])), LIM, 0).controls
    assert big[3] == 1.0 and big[0] == 1.0 and big[1] == 1.0     # clipped, never out of range


def test_attitude_setpoint_quaternion_and_mask():
    q_enu = quat_from_euler([0.1, -0.2, 0.3])
    m = attitude_setpoint(AttitudeCommand(q_d=q_enu, thrust=LIM.thrust_max * 0.4), LIM, 12_345_678)
    assert m.time_boot_ms == 12_345 and m.type_mask == 0b111
    assert m.thrust == pytest.approx(0.4)
    assert quat_equal(q_enu_flu_from_ned_frd(m.q), q_enu, atol=1e-6)
