"""PX4's timings as FC options (issue 13): the rate loop's one-cycle-stale setpoint hand-off and the
MAVLink hop as a setpoint delay; both ``[sitl.fc_timing]`` data, on for px4_sih only."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from mavlink_defs.config import ConfigError
from mavlink_defs.px4_modes import MainMode
from mavlink_defs.scenario import SCENARIO_DIR, load_scenario
from mavlink_defs.vehicle import load_vehicle
from sitl.config import FcTiming, load_sitl_config, sitl_config_from_mapping
from sitl.fc.flight_controller import FlightController
from sitl.fc.setpoint_delay import SetpointDelay

DELIVERY = load_vehicle("delivery")
DT = 0.001            # s  FC step (the runner's 1 kHz physics)
GYRO = 4              # FC steps per gyro sample (250 Hz, as px4_sih)
LEVEL = (1.0, 0.0, 0.0, 0.0)
ROLLED = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)   # 0.2 rad roll, FRD→NED


@dataclass
class Est:
    t: float
    omega_frd: tuple = (0.0, 0.0, 0.0)
    p_ned: tuple = (0.0, 0.0, -5.0)
    v_ned: tuple = (0.0, 0.0, 0.0)
    q: tuple = LEVEL
    on_ground: bool = False


T0 = 0.060            # s  the last step of ``_offboard``


def _offboard(**timing) -> FlightController:
    """An airborne FC in OFFBOARD attitude mode holding level at thrust 0.5 for 20 ms, at t = T0."""
    fc = FlightController(DELIVERY, {"IMU_GYRO_CUTOFF": 0.0, "IMU_DGYRO_CUTOFF": 0.0}, initially_armed=True,
                          **timing)
    for k in range(1, round(T0 / DT) + 1):
        t = k * DT
        fc.on_attitude_setpoint(t, 0b111, LEVEL, (0, 0, 0), 0.5)
        fc.update(t, DT, Est(t))
        if k == 40:
            assert fc.handle_command(176, (1, MainMode.OFFBOARD, 0, 0, 0, 0, math.nan), t).result == 0
    assert fc.offboard_active
    return fc


def _roll_cycles(fc: FlightController, n: int = 3) -> list[tuple[float, float]]:
    """Step the roll setpoint at T0; (roll torque, published roll-rate setpoint) per gyro sample."""
    fc.on_attitude_setpoint(T0, 0b111, ROLLED, (0, 0, 0), 0.5)
    rows = []
    for c in range(1, n + 1):
        t = T0 + c * GYRO * DT
        out = fc.update(t, GYRO * DT, Est(t))
        rows.append((float(out[0]), float(fc.attitude_target[1][0])))
    return rows


def test_handoff_rate_loop_uses_the_previous_attitude_output():
    # GIVEN the same roll step with and without the hand-off
    fresh = _roll_cycles(_offboard())
    handoff = _roll_cycles(_offboard(rate_sp_handoff=True))
    # THEN the attitude loop publishes the same rate setpoint in each cycle
    assert [r for _, r in handoff] == pytest.approx([r for _, r in fresh])
    assert fresh[0][1] > 0.5                       # 4.0 (MC_ROLL_P) × 0.2 rad, rad/s
    # and without the hand-off the rate loop acts on it in the same cycle
    assert fresh[0][0] > 0.0
    # but with it the rate loop runs first, on the previous cycle's (level) setpoint: no torque yet
    assert handoff[0][0] == 0.0
    # and one cycle later it does what the fresh FC did one cycle earlier (same rate error, fresh integrator)
    assert handoff[1][0] == pytest.approx(fresh[0][0], rel=1e-12)


def _hold_cycles(**timing) -> list[tuple[float, float]]:
    """Position hold (AUTO) starting rolled by 0.2 rad; (roll torque, thrust) per gyro sample."""
    fc = FlightController(DELIVERY, {"IMU_GYRO_CUTOFF": 0.0, "IMU_DGYRO_CUTOFF": 0.0}, initially_armed=True,
                          **timing)
    rows = []
    for c in range(1, 4):
        t = c * GYRO * DT
        out = fc.update(t, GYRO * DT, Est(t, q=ROLLED))
        rows.append((float(out[0]), float(out[3])))
    return rows


def test_handoff_in_the_position_loops_too():
    # GIVEN position hold (AUTO modes' position → attitude → rate cascade), rolled at the start
    fresh, handoff = _hold_cycles(), _hold_cycles(rate_sp_handoff=True)
    # THEN without the hand-off the first cycle already levels the vehicle with hover thrust
    assert fresh[0][0] < 0.0 and fresh[0][1] > 0.3
    # and with it the first cycle runs on the (idle) setpoint published before, the second on the first's
    assert handoff[0] == (0.0, 0.0)
    assert handoff[1][0] == pytest.approx(fresh[0][0], rel=1e-12)
    assert handoff[1][1] == fresh[0][1]


def test_handoff_also_delays_the_thrust_the_rate_loop_outputs():
    # GIVEN a thrust step in OFFBOARD attitude mode with the hand-off
    fc = _offboard(rate_sp_handoff=True)
    fc.on_attitude_setpoint(T0, 0b111, LEVEL, (0, 0, 0), 0.7)
    first = fc.update(T0 + 0.004, 0.004, Est(T0 + 0.004))
    second = fc.update(T0 + 0.008, 0.004, Est(T0 + 0.008))
    # THEN the wrench carries the old thrust for one cycle (PX4: thrust_body rides in vehicle_rates_setpoint)
    assert (first[3], second[3]) == (0.5, 0.7)


def _thrust_trace(delay: float, steps: int = 20) -> list[tuple[float, float]]:
    """Thrust step 0.5 → 0.7 arriving at T0 (after that step); (t, thrust out) per later 1 kHz step,
    gyro at every step."""
    fc = _offboard(setpoint_delay=delay)
    fc.on_attitude_setpoint(T0, 0b111, LEVEL, (0, 0, 0), 0.7)
    trace = []
    for k in range(1, steps + 1):
        t = T0 + k * DT
        trace.append((t, float(fc.update(t, DT, Est(t))[3])))
    return trace


@pytest.mark.parametrize("delay", [0.004, 0.010])
def test_delay_applies_a_setpoint_exactly_delay_later(delay):
    # GIVEN a setpoint arriving at t0 with the hop configured
    trace = _thrust_trace(delay)
    # THEN the FC keeps the old setpoint until T0 + delay and uses the new one from then on
    assert [thrust for _, thrust in trace] == [0.5 if t < T0 + delay - 1e-9 else 0.7 for t, _ in trace]
    assert next(t for t, thrust in trace if thrust == 0.7) == pytest.approx(T0 + delay, abs=1e-12)


def test_without_delay_a_setpoint_applies_at_once():
    trace = _thrust_trace(0.0)
    assert trace[0][1] == 0.7


def test_delayed_setpoints_keep_their_order_and_feed_the_watchdog_late():
    d = SetpointDelay(0.010)
    d.push(0.100, "a")
    d.push(0.101, "b")
    assert d.due(0.1099) == []
    assert d.due(0.110) == ["a"]
    assert d.due(0.2) == ["b"]
    assert len(d) == 0
    # the FC's watchdog counts a delayed setpoint only when it takes effect
    fc = FlightController(DELIVERY, initially_armed=True, setpoint_delay=0.010)
    fc.update(0.001, DT, Est(0.001))
    assert fc.on_attitude_setpoint(0.001, 0b111, LEVEL, (0, 0, 0), 0.5)
    fc.update(0.005, DT, Est(0.005))
    assert not fc.offboard_available
    fc.update(0.011, DT, Est(0.011))
    assert fc.offboard_available


def test_invalid_setpoint_is_refused_at_arrival_with_a_delay():
    fc = FlightController(DELIVERY, initially_armed=True, setpoint_delay=0.010)
    assert not fc.on_attitude_setpoint(0.001, 0b111, (2.0, 0.0, 0.0, 0.0), (0, 0, 0), 0.5)


def test_timing_is_off_by_default_and_on_for_px4_sih_only():
    # GIVEN every bundled scenario
    for name in sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")):
        timing = load_sitl_config(load_scenario(name)).fc_timing
        # THEN px4_sih models PX4's timings and every other one flies the FC as published
        if name == "px4_sih":
            assert timing.rate_sp_handoff and timing.setpoint_delay_s == pytest.approx(0.010)
        else:
            assert not timing.rate_sp_handoff and timing.setpoint_delay_s == 0.0, name
    assert FcTiming() == FcTiming(rate_sp_handoff=False, setpoint_delay_s=0.0)
    fc = FlightController(DELIVERY)
    assert not fc._handoff and fc._delay is None


@pytest.mark.parametrize("table, allowed", [
    ({"setpoint_delay_s": -0.001}, "allowed range"),
    ({"setpoint_delay_s": 1.0}, "allowed range"),
    ({"setpoint_delay_s": "8ms"}, "number"),
    ({"rate_sp_handoff": 1}, "true or false"),
    ({"handoff": True}, "unknown"),
])
def test_bad_fc_timing_is_a_one_line_error(table, allowed):
    with pytest.raises(ConfigError) as e:
        sitl_config_from_mapping({"physics_rate_hz": 1000.0, "fc_timing": table}, file="x.toml")
    msg = str(e.value)
    assert "\n" not in msg and "x.toml" in msg and "sitl.fc_timing." in msg
    assert allowed in msg.lower()


@pytest.mark.parametrize("delay", [-0.001, math.nan])
def test_fc_refuses_a_negative_or_nan_delay(delay):
    with pytest.raises(ValueError, match="setpoint delay"):
        FlightController(DELIVERY, setpoint_delay=delay)
