"""DO_GRIPPER through the FlightController, PX4 payload_deliverer semantics (pure, no sockets)."""

from __future__ import annotations

import math

import pytest

from mavlink_defs.mav import mav
from mavlink_defs.vehicle import load_vehicle
from sitl.fc import FlightController

GRIP, RELEASE, GRAB = mav.MAV_CMD_DO_GRIPPER, mav.GRIPPER_ACTION_RELEASE, mav.GRIPPER_ACTION_GRAB


def _cmd(fc, action, t=1.0):
    return fc.handle_command(GRIP, (1, action, 0, 0, 0, 0, 0), t)


def test_release_once_then_repeats_accepted_without_a_second_drop():
    fc = FlightController(load_vehicle("delivery"))
    assert not fc.gripper.take_drop()
    assert _cmd(fc, GRAB).result == mav.MAV_RESULT_ACCEPTED           # already grabbed: nothing to do
    assert not fc.gripper.take_drop()
    r = _cmd(fc, RELEASE, t=12.5)
    assert r.result == mav.MAV_RESULT_ACCEPTED and r.text == "Payload released"
    assert fc.gripper.take_drop() and not fc.gripper.take_drop()       # the simulation drops it once
    assert fc.gripper.t_released == 12.5
    again = _cmd(fc, RELEASE, t=13.0)                                  # a retry, or a second release
    assert again.result == mav.MAV_RESULT_ACCEPTED and not fc.gripper.take_drop()
    assert fc.gripper.t_released == 12.5
    assert _cmd(fc, GRAB).result == mav.MAV_RESULT_DENIED             # dropped: nothing to grab


@pytest.mark.parametrize("action", [7, -1, math.nan, math.inf])
def test_unknown_action_denied_without_effect(action):
    fc = FlightController(load_vehicle("delivery"))
    assert _cmd(fc, action).result == mav.MAV_RESULT_DENIED
    assert fc.gripper.attached and not fc.gripper.take_drop()


def test_vehicle_without_payload_has_no_gripper():
    veh = load_vehicle("paper")
    assert veh.payload_mass == 0.0
    fc = FlightController(veh)
    r = _cmd(fc, RELEASE)
    # PX4 with no gripper configured answers FAILED
    assert r.result == mav.MAV_RESULT_FAILED and not fc.gripper.take_drop()
