"""EKF2's gyro-bias states and process-noise timing in the px4_sih estimator (sitl.ekf_output, issue 13)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mavlink_defs.constants import STANDARD_GRAVITY
from mavlink_defs.scenario import load_scenario
from sitl.config import Sensors, load_sitl_config
from sitl.ekf_output import AxisKalman
from sitl.sensors import SensorModel


@pytest.mark.parametrize("dt", [0.004, 0.01])
def test_acceleration_process_noise_is_per_ekf_prediction_whatever_the_imu_rate(dt):
    # GIVEN an axis without tilt state (gyro_noise 0), EKF2_ACC_NOISE 0.35, EKF2_PREDICT_US 10 ms
    kf = AxisKalman(0.35, 0.9, 0.4, predict_dt=0.01)
    v0 = kf.covariance[1, 1]
    # WHEN predicted over 1 s at the IMU rate (250 Hz) or at EKF2's (100 Hz)
    for _ in range(round(1.0 / dt)):
        kf.predict(0.0, dt)
    # THEN the velocity variance grew by σ² · 10 ms per second, as EKF2's σ² · dt² per 10 ms prediction
    assert kf.covariance[1, 1] - v0 == pytest.approx(0.35 ** 2 * 0.01, rel=1e-9)


def _ramp_flight(gyro_bias_init, seconds=60.0, rate=0.02):
    """An axis whose acceleration error ramps at ``rate`` [m/s³] (a constant gyro bias tilting the
    estimate), GNSS at 8 Hz; the filter's states are never taken, so c is its whole estimate."""
    rng = np.random.default_rng(7)
    kf = AxisKalman(0.35, 0.9, 0.4, 0.015, gyro_bias_init=gyro_bias_init, gyro_bias_noise=0.001)
    dt, errs = 0.004, []
    p = v = 0.0
    for k in range(1, round(seconds / dt)):
        t = k * dt
        a_err = rate * t                       # measured − true acceleration
        kf.predict(a_err + 0.5 * rng.standard_normal(), dt)
        if k % 31 == 0:
            kf.fuse_position(p + 0.2 * rng.standard_normal())
            kf.fuse_velocity(v + 0.07 * rng.standard_normal())
        if t > seconds - 20.0:
            errs.append(kf.p - p)
    return kf, np.array(errs)


def test_gyro_bias_state_learns_the_tilt_rate_a_gyro_bias_drives():
    # GIVEN EKF2_GBIAS_INIT 0.1 rad/s, i.e. a fourth state c = ė [m/s³]
    kf, err = _ramp_flight(0.1)
    # THEN c converges on the true ramp (0.02 m/s³) and e on the accumulated error
    assert kf.c == pytest.approx(0.02, rel=0.25)
    assert kf.e == pytest.approx(0.02 * 60.0, rel=0.1)
    # and the position error stays small; without the state (EKF2_GBIAS_INIT 0) the filter lags the ramp
    _, err3 = _ramp_flight(0.0)
    assert kf.covariance.shape == (4, 4)
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * np.sqrt(np.mean(err3 ** 2))


def test_take_bias_resets_the_state_and_keeps_the_covariance():
    kf, _ = _ramp_flight(0.1, seconds=20.0)
    c, P = kf.c, kf.covariance
    assert kf.take_bias() == c and kf.c == 0.0
    assert np.array_equal(kf.covariance, P)


def _hover(cfg, seed, seconds=40.0, yaw=math.pi / 2):
    """Horizontal estimate error N, E [m] of a level hover facing ``yaw`` (NED), from 5 s on, at 125 Hz."""
    q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    sm = SensorModel(cfg, np.random.default_rng(seed))
    out = []
    for k in range(round(seconds * 250)):
        e = sm.measure(k * 0.004, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), q, (0.0, 0.0, 0.0),
                       (0.0, 0.0, -STANDARD_GRAVITY), False)
        if k % 2 == 0 and k >= 1250:
            out.append(e.p_ned[:2].copy())
    return np.array(out), sm


def test_px4_sih_turns_on_ekf2s_gyro_bias_states_with_its_defaults():
    cfg = load_sitl_config(load_scenario("px4_sih")).sensors
    assert (cfg.ekf_gyr_bias_init, cfg.ekf_gyr_bias_noise, cfg.ekf_gyr_bias_lim) == (0.1, 0.001, 0.15)
    # and the default keeps them off (the other scenarios' estimators are unchanged)
    assert Sensors().ekf_gyr_bias_init == 0.0


def test_gyro_bias_estimate_is_bounded_by_ekf2_gyr_b_lim():
    cfg = load_sitl_config(load_scenario("px4_sih")).sensors
    _, sm = _hover(cfg, 3, seconds=30.0)
    gb = sm._ekf._gb
    assert all(abs(b) <= cfg.ekf_gyr_bias_lim for b in gb) and any(b != 0.0 for b in gb)


def test_px4_sih_hover_estimate_error_is_px4s():
    # GIVEN px4_sih's estimator in a hover facing east (as in the reference spiral), seeds 1-4
    cfg = load_sitl_config(load_scenario("px4_sih")).sensors
    rms = np.median([np.sqrt(np.mean(_hover(cfg, s)[0] ** 2, axis=0)) for s in range(1, 5)], axis=0)
    # THEN the horizontal estimate error (estimate − truth) is of PX4 SIH's size: the five reference
    # flights' spiral medians are N 17.6 cm, E 8.0 cm (companion/data/fidelity/px4_sih*.mcap);
    # without the gyro-bias states and with the IMU-rate process noise it was N 22, E 10 cm
    n, e = rms
    assert 0.10 < n < 0.21 and 0.05 < e < 0.095, rms
    assert n > e


def test_warm_up_settles_the_covariance_and_leaves_the_state():
    # GIVEN a fresh axis with EKF2's gyro-bias state (initial σ 0.1 rad/s), moving at 1.5 m/s
    kf = AxisKalman(0.35, 0.9, 0.4, 0.015, p0=2.0, v0=1.5, gyro_bias_init=0.1, gyro_bias_noise=0.001)
    c0 = kf.covariance[3, 3]
    # WHEN warmed up for 6 s at 250 Hz with GNSS at 8 Hz (EKF2 at rest between boot and arming)
    kf.warm_up(6.0, 0.004, 0.125)
    # THEN the state is as it was and the gyro-bias variance has been learned down
    assert (kf.p, kf.v, kf.e, kf.c) == (2.0, 1.5, 0.0, 0.0)
    assert kf.covariance[3, 3] < 0.05 * c0
    assert kf.covariance[0, 0] < 0.9 ** 2


def test_px4_sih_estimator_starts_warmed_up():
    # GIVEN px4_sih (ekf_preflight_s 6) and the same without the warm-up
    cfg = load_sitl_config(load_scenario("px4_sih")).sensors
    assert cfg.ekf_preflight_s == 6.0
    var = []
    for c in (cfg, dataclasses.replace(cfg, ekf_preflight_s=0.0)):
        sm = SensorModel(c, np.random.default_rng(1))
        sm.measure(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                   (0.0, 0.0, -STANDARD_GRAVITY), True)
        var.append(sm._ekf._kf[0].covariance[3, 3])
    # THEN its filter flies with the gyro-bias variance of 6 s at rest, far below the switch-on σ²
    assert var[0] < 0.05 * var[1]
