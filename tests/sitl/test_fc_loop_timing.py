"""FC loops run on new gyro samples (PX4 mc_rate_control on vehicle_angular_velocity), yaw torque low-pass,
and the attitude step harness on the px4_sih scenario."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from mavlink_defs.px4_modes import MainMode
from mavlink_defs.scenario import load_scenario
from mavlink_defs.vehicle import load_vehicle
from sitl.config import load_sitl_config
from sitl.fc.flight_controller import FlightController
from sitl.fc.step_response import attitude_step, step_metrics

DELIVERY = load_vehicle("delivery")


@dataclass
class Est:
    t: float
    omega_frd: tuple
    p_ned: tuple = (0.0, 0.0, -5.0)
    v_ned: tuple = (0.0, 0.0, 0.0)
    q: tuple = (1.0, 0.0, 0.0, 0.0)
    on_ground: bool = False


def _offboard_fc(overrides=None):
    fc = FlightController(DELIVERY, overrides, initially_armed=True)
    for k in range(30):
        t = 0.001 * (k + 1)
        fc.on_attitude_setpoint(t, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.5)
        fc.update(t, 0.001, Est(t, (0.0, 0.0, 0.0)))
    assert fc.handle_command(176, (1, MainMode.OFFBOARD, 0, 0, 0, 0, math.nan), 0.03).result == 0
    return fc


def test_loops_run_only_on_a_new_gyro_sample():
    # GIVEN an FC in OFFBOARD attitude mode
    fc = _offboard_fc()
    t = 0.031
    fc.on_attitude_setpoint(t, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.5)
    first = fc.update(t, 0.001, Est(0.031, (0.5, 0.0, 0.0)))
    # WHEN the estimate keeps the same sample time (held between IMU samples) but its rates change
    held = fc.update(t + 0.001, 0.001, Est(0.031, (-3.0, 0.0, 0.0)))
    # THEN the output is held (the rate loop did not run on a stale sample)
    assert np.array_equal(first, held)
    # and WHEN a new sample arrives THEN the rate loop reacts to it
    new = fc.update(t + 0.002, 0.001, Est(0.033, (-3.0, 0.0, 0.0)))
    assert new[0] > first[0]


def _yaw_torque_response(cutoff):
    fc = _offboard_fc({"MC_YAW_TQ_CUTOFF": cutoff, "MC_YAWRATE_I": 0.0, "IMU_GYRO_CUTOFF": 0.0})
    out = []
    for k in range(1, 200):
        t = 0.03 + 0.001 * k
        fc.on_attitude_setpoint(t, 0b111, (1, 0, 0, 0), (0, 0, 0), 0.5)
        out.append(fc.update(t, 0.001, Est(t, (0.0, 0.0, -0.5)))[2])
    return np.array(out)


def test_yaw_torque_is_low_passed_at_mc_yaw_tq_cutoff():
    # GIVEN a yaw-rate error appearing as a step
    unfiltered = _yaw_torque_response(0.0)
    filtered = _yaw_torque_response(2.0)
    # THEN without the filter the yaw torque jumps at once, with PX4's 2 Hz it rises with τ = 80 ms
    assert unfiltered[1] == pytest.approx(unfiltered[-1], rel=0.05)
    tau = 1 / (2 * math.pi * 2.0)
    k = round(tau / 0.001)
    assert filtered[k] / unfiltered[k] == pytest.approx(1 - math.exp(-1), abs=0.05)


def test_step_metrics_of_a_first_order_response():
    # GIVEN a first-order response with τ = 0.25 s (1/MC_ROLL_P for PX4's default 4.0)
    t = np.arange(0.0, 3.0, 0.001)
    y = 0.2 * (1 - np.exp(-t / 0.25))
    m = step_metrics(t, y, 0.2)
    # THEN rise 10–90 % is τ ln 9, t50 τ ln 2, no overshoot
    assert m.rise_s == pytest.approx(0.25 * math.log(9), abs=0.002)
    assert m.t50_s == pytest.approx(0.25 * math.log(2), abs=0.002)
    assert m.overshoot == 0.0


def test_px4_sih_roll_step_is_attitude_p_limited():
    # GIVEN the px4_sih scenario's FC (PX4 defaults) on its vehicle, IMU at SIH's 250 Hz
    sc = load_scenario("px4_sih")
    fc_params = load_sitl_config(sc).fc
    m, _ = attitude_step(sc.vehicle, fc_params, axis="roll", step=0.2, imu_rate_hz=250.0, tau=0.05)
    # THEN the response is the attitude P loop's (t50 ≈ ln2 / MC_ROLL_P) with no overshoot
    assert m.t50_s == pytest.approx(math.log(2) / fc_params["MC_ROLL_P"], rel=0.15)
    assert m.overshoot < 0.05
    # and a stiffer attitude gain makes it faster (the parameter reaches the loop)
    m6, _ = attitude_step(sc.vehicle, {**fc_params, "MC_ROLL_P": 6.5}, axis="roll", step=0.2, imu_rate_hz=250.0,
                          tau=0.05)
    assert m6.t50_s < 0.8 * m.t50_s
