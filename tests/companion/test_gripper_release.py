"""PayloadRelease: DO_GRIPPER (release) sent once at the event, its ACK taken; a missing ACK is not fatal."""

from __future__ import annotations

from companion.link.client import PendingCommand
from companion.link.gripper import PayloadRelease
from mavlink_defs.mav import mav

EVENTS = ((0.0, "takeoff"), (5.0, "spiral"), (20.0, "payload_release"), (35.0, "land"))


class _Client:
    """What PayloadRelease uses of MavlinkClient: command() and take_result()."""

    def __init__(self) -> None:
        self.sent: list[tuple] = []
        self.pc: PendingCommand | None = None

    def command(self, cmd, *params, optional=False):
        self.sent.append((cmd, params, optional))
        self.pc = PendingCommand(cmd, params, optional)
        return self.pc

    def take_result(self, pc, *, must_accept=True):
        assert not must_accept           # a refused release must not raise
        return pc.result


def test_sent_once_at_the_event_and_ack_taken():
    c, pr = _Client(), PayloadRelease(EVENTS)
    assert pr.step(c, 19.99, 20.5) is None and not c.sent
    assert pr.step(c, 20.0, 20.51) == "payload_release_sent"
    assert c.sent == [(mav.MAV_CMD_DO_GRIPPER, (1.0, mav.GRIPPER_ACTION_RELEASE), True)]
    assert pr.step(c, 20.01, 20.52) is None               # no ACK yet
    c.pc.result = mav.MAV_RESULT_ACCEPTED
    assert pr.step(c, 20.02, 20.53) == "payload_release_ack"
    assert pr.step(c, 25.0, 25.5) is None and len(c.sent) == 1
    assert pr.to_json() == {"t_event_s": 20.0, "t_fc_s": 20.51, "result": "MAV_RESULT_ACCEPTED", "released": True}


def test_refused_or_unanswered_release_is_reported_not_raised():
    c, pr = _Client(), PayloadRelease(EVENTS)
    pr.step(c, 20.0, 20.5)
    c.pc.result = mav.MAV_RESULT_FAILED                    # PX4 with PD_GRIPPER_TYPE −1 (no gripper)
    assert pr.step(c, 20.1, 20.6) == "payload_release_ack"
    assert pr.to_json()["released"] is False and pr.to_json()["result"] == "MAV_RESULT_FAILED"
    c, pr = _Client(), PayloadRelease(EVENTS)
    pr.step(c, 20.0, 20.5)
    c.pc.timed_out = True                                  # retries used up (client.service_commands)
    assert pr.step(c, 20.1, 20.6) == "payload_release_no_ack"
    assert pr.to_json()["result"] == "NO_ACK" and not pr.to_json()["released"]


def test_no_event_no_command():
    c, pr = _Client(), PayloadRelease(((0.0, "spiral"), (30.0, "done")))
    assert pr.step(c, 100.0, 100.0) is None and not c.sent and pr.to_json() is None


def test_client_drops_an_unanswered_optional_command_and_stops_retrying_in_progress(monkeypatch):
    import time

    import pytest

    from companion.errors import CompanionError
    from companion.link.client import MavlinkClient
    from tests.conftest import free_udp_port

    c = MavlinkClient(f"udpout:127.0.0.1:{free_udp_port()}", ack_timeout_s=0.0, retries=2)   # nobody answers
    try:
        clock = [0.0]
        monkeypatch.setattr(time, "monotonic", lambda: clock[0])
        opt = c.command(mav.MAV_CMD_DO_GRIPPER, 1, 0, optional=True)
        for _ in range(5):
            clock[0] += 1.0
            c.service_commands()                           # never raises for an optional command
        assert opt.timed_out and opt.attempts == 3 and mav.MAV_CMD_DO_GRIPPER not in c.pending
        waiting = c.command(mav.MAV_CMD_DO_GRIPPER, 1, 0)
        waiting.in_progress = True                         # ACK IN_PROGRESS: wait for the final answer
        for _ in range(5):
            clock[0] += 1.0
            c.service_commands()
        assert waiting.attempts == 1
        c.command(mav.MAV_CMD_NAV_LAND)                    # a required command still times out
        with pytest.raises(CompanionError):
            for _ in range(5):
                clock[0] += 1.0
                c.service_commands()
    finally:
        c.close()
