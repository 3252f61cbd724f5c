"""Payload release on the wire (issue 13): the companion's DO_GRIPPER at the mission's event, the
SITL's COMMAND_ACK and the mass drop, all read back from the flight's recording.

The flight is the delivery mission shortened (6 s spiral, release 2 s into it) in attitude mode,
lockstep over loopback UDP, both sides recorded and merged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.flight import FlightOptions, fly
from harness.engine import fly_in_process
from mavlink_defs.mav import mav
from mavlink_defs.recording.reader import iter_json, iter_raw
from mavlink_defs.scenario import load_scenario
from tests.integration.helpers import SitlProcess

pytestmark = pytest.mark.integration

DELIVERY = load_scenario("delivery")
SPIRAL_S, RELEASE_S = 6.0, 2.0
RELEASE = (mav.MAV_CMD_DO_GRIPPER, 1, mav.GRIPPER_ACTION_RELEASE)


def _short_delivery(path: Path) -> Path:
    text = Path(DELIVERY.path).read_text()
    for old, new in (("duration_s = 30.0", f"duration_s = {SPIRAL_S}"),
                     ("steady_window_s = [5.0, 30.0]", f"steady_window_s = [1.0, {SPIRAL_S}]"),
                     ("payload_release_s = 15.0", f"payload_release_s = {RELEASE_S}")):
        assert old in text, f"delivery.toml no longer has {old!r}"
        text = text.replace(old, new)
    path.write_text(text)
    return path


def _messages(log: Path, direction: str) -> list[tuple[int, object]]:
    """(log time [ns], decoded message) of one raw channel, in order."""
    parser = mav.MAVLink(None)
    out = []
    for t_ns, _, data in iter_raw(log, direction):
        out += [(t_ns, m) for m in parser.parse_buffer(bytearray(data)) or []]
    return out


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """(recording, FlightResult, scenario path) of the short delivery over UDP in lockstep."""
    d = tmp_path_factory.mktemp("delivery")
    log, sc = d / "flight.mcap", _short_delivery(d / "s.toml")
    res = fly(FlightOptions(scenario=str(sc), mode="attitude", log_path=str(log), progress=False))
    return log, res, sc


def test_release_command_ack_and_mass_drop_at_the_event(flight):
    log, res, _ = flight
    result = res.to_json()
    assert result["completed"], result.get("reason")
    # the command: one DO_GRIPPER release, sent with the state at the event's trajectory time
    cmds = [(t, m) for t, m in _messages(log, "companion.tx")
            if m.get_type() == "COMMAND_LONG" and m.command == mav.MAV_CMD_DO_GRIPPER]
    assert len(cmds) == 1, cmds
    t_cmd, cmd = cmds[0]
    assert (cmd.target_system, cmd.target_component, cmd.param2) == (1, 1, mav.GRIPPER_ACTION_RELEASE)
    events = {d["event"]: d for _, _, d in iter_json(log, "/companion/events")}
    t_fly = events["fly_start"]["t"]
    t_release = t_fly + DELIVERY.companion["trajectory"]["takeoff_time_s"] + RELEASE_S
    rate_hz = DELIVERY.companion["attitude_rate_hz"]
    # the first state at or after the event: within one control period (+1 µs for float rounding)
    assert 0.0 <= t_cmd * 1e-9 - t_release < 1.0 / rate_hz + 1e-6, (t_cmd, t_release)
    # on the SITL side it arrives before the setpoint that answers the same state (lockstep order)
    rx = _messages(log, "sitl.offboard.rx")
    i = next(k for k, (_, m) in enumerate(rx) if m.get_type() == "COMMAND_LONG" and m.command == cmd.command)
    sp = next(m for _, m in rx[i:] if m.get_type() == "SET_ATTITUDE_TARGET")
    assert sp.time_boot_ms * 1_000_000 == t_cmd
    # the ACK: ACCEPTED, addressed to the companion, at that FC time
    acks = [(t, m) for t, m in _messages(log, "sitl.offboard.tx")
            if m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_DO_GRIPPER]
    assert len(acks) == 1, acks
    t_ack, ack = acks[0]
    assert ack.result == mav.MAV_RESULT_ACCEPTED and t_ack == t_cmd
    assert (ack.target_system, ack.target_component) == (1, mav.MAV_COMP_ID_ONBOARD_COMPUTER)
    # the mass: the SITL's event at that instant, and the truth channel's mass before and after
    m_true = DELIVERY.vehicle.mass * DELIVERY.sitl["uncertainty"]["mass"]
    m_payload = DELIVERY.vehicle.payload_mass * DELIVERY.sitl["uncertainty"]["mass"]
    (t_ev, _, ev), = list(iter_json(log, "/sitl/events"))
    assert ev["event"] == "payload_release" and t_ev == t_cmd
    assert ev["mass_before_kg"] == pytest.approx(m_true) and ev["mass_after_kg"] == pytest.approx(m_true - m_payload)
    truth = [(t, d["mass"]) for t, _, d in iter_json(log, "/sitl/truth")]
    assert all(m == pytest.approx(m_true) for t, m in truth if t <= t_cmd)
    assert all(m == pytest.approx(m_true - m_payload) for t, m in truth if t > t_cmd)
    assert result["payload_release"]["released"] and result["payload_release"]["result"] == "MAV_RESULT_ACCEPTED"


def test_in_process_engine_releases_identically(flight):
    # the release keeps lockstep deterministic: the in-process engine (same SITL and companion
    # loops over an in-memory link) flies the same states and commands, step for step
    _, res, sc = flight
    other = fly_in_process(load_scenario(sc), mode="attitude")
    assert other.to_json()["payload_release"] == res.to_json()["payload_release"]

    def rows(r):
        return np.array([np.concatenate([[s.state.t], s.state.p, s.state.v, s.state.q, s.state.omega])
                         for s in r.samples])
    a, b = rows(res), rows(other)
    assert a.shape == b.shape and np.array_equal(a, b), "in-process and UDP lockstep runs differ"


def test_second_release_is_acknowledged_without_dropping_again(tmp_path):
    # GIVEN a SITL recording its truth and events, WHEN two releases and a grab arrive
    rec = tmp_path / "sitl.mcap"
    s = SitlProcess("--record", str(rec), scenario="delivery")
    try:
        s.wait_type("HEARTBEAT", 10.0)
        answers = []
        for params in (RELEASE, RELEASE, (mav.MAV_CMD_DO_GRIPPER, 1, mav.GRIPPER_ACTION_GRAB),
                       (mav.MAV_CMD_DO_GRIPPER, 1, 7)):
            ack = s.command(*params)
            answers.append((ack.result, s.wait_type("STATUSTEXT", 2.0).text))   # sent right after its ACK
    finally:
        s.close()
    # THEN: the first releases, a repeat is ACCEPTED as PX4 does for a satisfied action (a retry must
    # get the same answer) but drops nothing; the dropped payload cannot be grabbed; a bad action is DENIED
    assert answers == [(mav.MAV_RESULT_ACCEPTED, "Payload released"),
                       (mav.MAV_RESULT_ACCEPTED, "Gripper: payload already released"),
                       (mav.MAV_RESULT_DENIED, "Gripper: payload dropped, nothing to grab"),
                       (mav.MAV_RESULT_DENIED, "Gripper: unknown action")], answers
    events = [d for _, _, d in iter_json(rec, "/sitl/events")]
    assert [e["event"] for e in events] == ["payload_release"], events
