"""``harness.pair.flight_timeouts``: which of the SITL's lockstep time-outs count against a flight."""

from __future__ import annotations

from harness.pair import flight_timeouts

STDERR = "\n".join([
    "sitl: lockstep engaged",
    "sitl: lockstep: no setpoint for t=1070000 us within 2.5 s, free-running",     # mid-flight: counts
    "sitl: lockstep: re-engaged",
    "sitl: lockstep: no setpoint for t=12004000 us within 2.5 s, free-running",    # after the companion left
    "sitl: lockstep: 3 unanswered states re-sent",
])


def test_only_time_outs_up_to_the_companions_last_state_count():
    assert flight_timeouts(STDERR, {"sim_s": 12.0}) == 1
    assert flight_timeouts(STDERR, {"sim_s": 12.004}) == 2      # the last state itself counts


def test_without_a_result_every_time_out_counts():
    assert flight_timeouts(STDERR, {}) == 2
    assert flight_timeouts("sitl: lockstep engaged", {"sim_s": 1.0}) == 0
