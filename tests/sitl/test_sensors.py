"""EKF-like output: noiseless is truth, noise has the declared standard deviations, seeded."""

from __future__ import annotations

import math

import numpy as np

from mavlink_defs import frames
from sitl.config import Sensors
from sitl.sensors import SensorModel

TRUTH = ((1.0, 2.0, -3.0), (0.1, -0.2, 0.3), tuple(frames.quat_from_euler((0.1, 0.2, 0.3)).tolist()),
         (0.01, 0.02, 0.03), (0.0, 0.0, -9.8))


def test_noiseless_returns_truth():
    s = SensorModel(Sensors(noiseless=True), np.random.default_rng(0))
    e = s.measure(1.5, *TRUTH, True)
    assert e.t == 1.5 and e.on_ground is True
    for got, want in zip((e.p_ned, e.v_ned, e.q, e.omega_frd, e.accel_frd), TRUTH):
        assert np.array_equal(got, want)


def test_noise_standard_deviations():
    cfg = Sensors(noiseless=False, position_std=0.015, velocity_std=0.02, attitude_std_deg=0.2,
                  gyro_std=0.003, accel_std=0.05)
    s = SensorModel(cfg, np.random.default_rng(1))
    n = 20000
    es = [s.measure(0.0, *TRUTH, False) for _ in range(n)]
    p = np.array([e.p_ned for e in es]) - TRUTH[0]
    v = np.array([e.v_ned for e in es]) - TRUTH[1]
    w = np.array([e.omega_frd for e in es]) - TRUTH[3]
    a = np.array([e.accel_frd for e in es]) - TRUTH[4]
    q0 = np.array(TRUTH[2])
    ang = np.array([2 * frames.quat_multiply(frames.quat_conjugate(q0), e.q)[1:] for e in es])
    # 20000 samples: the sample std is within ±3 % at > 5σ
    for x, sd in ((p, 0.015), (v, 0.02), (w, 0.003), (a, 0.05), (ang, math.radians(0.2))):
        assert np.allclose(x.std(axis=0), sd, rtol=0.03)
        assert np.allclose(x.mean(axis=0), 0.0, atol=4 * sd / math.sqrt(n) * 1.5)
    assert np.allclose([np.linalg.norm(e.q) for e in es], 1.0, atol=1e-12)
    assert all(e.q[0] >= 0 for e in es)


def test_sensor_noise_is_seeded():
    cfg = Sensors(noiseless=False)
    a = SensorModel(cfg, np.random.default_rng(7))
    b = SensorModel(cfg, np.random.default_rng(7))
    for _ in range(100):
        ea, eb = a.measure(0.0, *TRUTH, False), b.measure(0.0, *TRUTH, False)
        assert np.array_equal(ea.p_ned, eb.p_ned) and np.array_equal(ea.q, eb.q)
