"""Fuzzing both MAVLink inputs while a lockstep flight is in OFFBOARD (issue 6 "Fuzzing")."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from harness.fuzz import KINDS, _Injector, accuracy_difference, run_flight
from mavlink_defs.mav import mav

pytestmark = pytest.mark.integration

FRAMES = 50_000
DURATION_S = 12.0     # s of FC time: the fuzzed flight outlasts 5 s of flood at 10,000 frames/s here


def test_fuzzing_50k_frames_mid_flight_changes_nothing_and_is_counted():
    ref = run_flight("paper", DURATION_S, 1)
    fz = run_flight("paper", DURATION_S, 1, frames=FRAMES, rate=10_000.0, fuzz_seed=1)
    # every frame went out while the vehicle was in OFFBOARD (the injector sends only then), at the flood rate
    assert fz["frames_sent"] >= FRAMES and fz["offboard_seen"]
    # (10,000/s asked; some pacing slack) over the time the injector was not kept waiting for a CPU:
    # it runs in this process, and on a loaded machine the wall time also counts the others' turns
    busy_s = fz["fuzz_wall_s"] - fz["fuzz_cpu_wait_s"]
    assert fz["frames_sent"] / busy_s > 8000, (fz["fuzz_wall_s"], fz["fuzz_cpu_wait_s"])
    for to in ("sitl", "companion"):
        assert set(fz["sent"][to]) == set(KINDS)
    # no crash, no escaped exception: both processes ended normally and the flight completed
    assert fz["sitl_exit"] == 0 and fz["companion"]["completed"] and ref["companion"]["completed"]
    # lockstep is deterministic, so "unchanged accuracy" is exact: not one state or setpoint was disturbed
    # (time-outs after the companion's last state, the SITL noticing it left, are not counted)
    assert fz["lockstep_timeouts"] == ref["lockstep_timeouts"] == 0
    assert accuracy_difference(ref["companion"], fz["companion"]) == 0.0
    assert fz["companion"]["steps"] == ref["companion"]["steps"]
    # rejected input is counted by kind on both sides
    srej, crej = fz["sitl_rejected"], fz["companion"]["rejected"]
    for k in ("bad_crc", "bad_prefix", "truncated", "unknown_msgid", "wrong_target", "invalid_setpoint"):
        assert srej.get(k, 0) > 0, (k, srej)
    for k in ("bad_crc", "truncated", "unknown_msgid", "wrong_target", "other_system", "invalid_state"):
        assert crej.get(k, 0) > 0, (k, crej)
    # wrong-target frames are all caught (each one is a plausible setpoint or command for another system)
    # (≥ 99 %: a flood can overflow a loopback socket buffer, and the kernel drops a few datagrams)
    assert srej["wrong_target"] >= 0.99 * fz["sent"]["sitl"]["wrong_target"]
    assert crej["wrong_target"] >= 0.99 * fz["sent"]["companion"]["wrong_target"]   # (+ ACKs the SITL sent others)
    assert crej["other_system"] >= 0.99 * fz["sent"]["companion"]["foreign_source"]
    # nearly every frame is accounted for as a rejection (the rest: foreign messages no handler reads)
    # (bad_values frames go out as 8 message types; the 7 that are not ODOMETRY reach no handler and
    # are not counted: 7/8 of 1/8 of all frames, so about 89 % are counted; 0.9 was marginal)
    assert sum(crej.values()) >= 0.85 * sum(fz["sent"]["companion"].values()), crej
    # without fuzz nothing is rejected but what the SITL streamed before its first heartbeat locked our link
    assert not {k: v for k, v in ref["companion"]["rejected"].items() if k != "before_lock"}
    # reported as STATUSTEXT, rate-limited to one per second of sim time
    assert 1 <= fz["reject_reports"] <= DURATION_S + 2, fz["reject_reports"]


def _heartbeat(custom_mode: int) -> bytes:
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    return bytes(m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, custom_mode,
                                    mav.MAV_STATE_ACTIVE).pack(m))


def test_injector_paces_at_the_asked_rate_on_its_own_clock():
    # GIVEN the relay's injector (10,000 frames/s asked) and a SITL heartbeat reporting OFFBOARD
    # WHEN the relay calls it every 1 ms of its clock for 1 s, stalls 50 ms, then goes on
    # THEN it has sent the asked rate's frames exactly, catches up on the stall, and stops at OFFBOARD's end
    # (the integration test's wall-clock rate also counts the machine's load; this is the pacing law)
    inj = _Injector(frames=50_000, rate=10_000.0, fuzz_seed=1)
    sent = []
    px = SimpleNamespace(a_addr=("127.0.0.1", 9), send_to_a=sent.append, send_to_b=sent.append)
    inj.on_a(_heartbeat(6 << 16))                      # PX4 main mode 6: OFFBOARD
    for i in range(1001):
        inj.inject(px, i / 1000)
    assert inj.state["n"] == len(sent) == 10_001       # the first at t = 0, then 10 per ms
    inj.inject(px, 1.05)                               # 500 due: at most 200 per call
    assert inj.state["n"] == 10_201
    inj.inject(px, 1.05)
    inj.inject(px, 1.05)
    assert inj.state["n"] == 10_501                    # caught up, not ahead
    inj.on_a(_heartbeat(4 << 16))                      # AUTO: no more frames
    inj.inject(px, 2.0)
    assert inj.state["n"] == 10_501 and inj.state["seen_offboard"]
