"""Lockstep: the SITL advances only when answered, and two runs with one seed are identical."""

from __future__ import annotations

import time

import pytest

from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import MainMode
from tests.integration.helpers import SitlProcess

pytestmark = pytest.mark.integration


def _lockstep_flight(seed: int, n_states: int = 600):
    """Echo client: arm, OFFBOARD, a fixed thrust/torque programme, answering every ODOMETRY.

    Commands are sent at fixed state counts, so everything the SITL sees is a function of the
    state stream alone. Returns the list of (time_usec, x, y, z, q...) of the states received.
    """
    s = SitlProcess("--seed", str(seed), scenario="delivery", realtime=False)
    try:
        s.wait_type("HEARTBEAT", 5.0)
        s.mav.command_long_send(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                mav.MAVLINK_MSG_ID_ODOMETRY, 2000, 0, 0, 0, 0, 0)
        states = []
        controls = [0.0] * 8
        deadline = time.monotonic() + 60
        while len(states) < n_states:
            assert time.monotonic() < deadline, "lockstep flight took too long"
            for m in s.recv(0.5, early=True):
                if m.get_type() != "ODOMETRY":
                    continue
                if states and m.time_usec == states[-1][0]:
                    # while the clock waits at t = 0 it repeats the state: answer, do not count
                    s.mav.set_actuator_control_target_send(m.time_usec, 0, 1, 1, controls)
                    continue
                k = len(states)
                states.append((m.time_usec, m.x, m.y, m.z, *m.q, m.vx, m.vy, m.vz))
                if k == 100:
                    s.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                if k == 200:
                    s.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MainMode.OFFBOARD, 0, 0, 0, 0, 0)
                if k >= 200:
                    controls[3] = 0.6
                    controls[0] = 0.02 if k > 400 else 0.0
                s.mav.set_actuator_control_target_send(m.time_usec, 0, 1, 1, controls)
        return states
    finally:
        s.close()


def test_two_lockstep_runs_with_one_seed_are_identical():
    a = _lockstep_flight(3)
    b = _lockstep_flight(3)
    assert a[0][0] == 0, "lockstep starts at t = 0"
    assert [x[0] for x in a] == [x[0] for x in b]
    assert a == b
    # and the vehicle really flew (rose off the pad): not a trivially constant trajectory
    assert min(x[3] for x in a) < -0.1


def test_lockstep_state_times_step_by_the_requested_interval():
    a = _lockstep_flight(5, n_states=300)
    dts = {b[0] - a_[0] for a_, b in zip(a[1:], a[2:])}
    assert dts == {2000}, dts
