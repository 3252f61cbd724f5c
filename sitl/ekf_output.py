"""EKF2-like estimator output on SIH-like sensors: what PX4 streams in ODOMETRY when flying SIH.

Structure (PX4 at 02e73e3b):

- IMU at ``imu_rate_hz`` (SIH's loop rate): gyro = ω + n_g, accelerometer = f + n_a, white, per body
  axis, σ as ``Sih::reconstruct_sensors_signals`` draws them when armed
  (``src/modules/simulation/simulator_sih/sih.cpp``: accel 0.5, 1.7, 1.4 m/s², gyro 0.14, 0.07, 0.03 rad/s).
- GNSS at ``gps_rate_hz`` (``SensorGpsSim``: 125 ms, position noise 0.2, 0.2, 0.5 m N/E/D, velocity
  noise 0.06, 0.077, 0.158 m/s; it reports h_acc 0.9 m, v_acc 1.78 m, s_acc 0.4 m/s).
- Position/velocity: per NED axis a two-state Kalman filter driven by the measured acceleration
  (process noise EKF2_ACC_NOISE) and corrected by each GNSS sample with EKF2's observation noise:
  position σ = max(h_acc, EKF2_GPS_P_NOISE) (height max(v_acc, 1.5·EKF2_GPS_P_NOISE)), velocity
  σ = max(s_acc, EKF2_GPS_V_NOISE) (``gps_control.cpp``, ``gnss_height_control.cpp``). This is the
  translational part of EKF2 with its output predictor (no fusion-horizon delay: the airframe sets
  EKF2_GPS_DELAY 0); EKF2's bias states, baro aiding and attitude coupling are left out.
- Output: updated at the IMU rate and held in between (one IMU sample of delay at most).

Frames: NED world, FRD body, SI units.
"""

from __future__ import annotations

import math

__all__ = ["AxisKalman", "gnss_observation_std"]


def gnss_observation_std(h_acc: float, v_acc: float, s_acc: float, p_noise: float, v_noise: float
                         ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """EKF2's GNSS observation σ: position (N, E, D) [m] and velocity (N, E, D) [m/s].

    ``gps_control.cpp``: pos max(h_acc, EKF2_GPS_P_NOISE); ``gnss_height_control.cpp``: height
    max(v_acc, 1.5·EKF2_GPS_P_NOISE); velocity max(s_acc, EKF2_GPS_V_NOISE, 0.01).
    """
    rp = max(h_acc, p_noise)
    rh = max(v_acc, 1.5 * p_noise)
    rv = max(s_acc, v_noise, 0.01)
    return (rp, rp, rh), (rv, rv, rv)


class AxisKalman:
    """Constant-acceleration-input Kalman filter of one axis: state (p [m], v [m/s]).

    Parameters
    ----------
    acc_noise : float
        Process noise: σ of the acceleration input [m/s²] (EKF2_ACC_NOISE).
    pos_std, vel_std : float
        Observation σ of position [m] and velocity [m/s] (``gnss_observation_std``).
    p0, v0 : float
        Initial state; the initial covariance is the observation variance.
    """

    __slots__ = ("p", "v", "_q2", "_rp2", "_rv2", "_ppp", "_ppv", "_pvv")

    def __init__(self, acc_noise: float, pos_std: float, vel_std: float, p0: float = 0.0, v0: float = 0.0) -> None:
        self.p, self.v = float(p0), float(v0)
        self._q2 = float(acc_noise) ** 2
        self._rp2, self._rv2 = float(pos_std) ** 2, float(vel_std) ** 2
        self._ppp, self._ppv, self._pvv = self._rp2, 0.0, self._rv2

    @property
    def covariance(self) -> tuple[float, float, float]:
        """(P_pp [m²], P_pv [m²/s], P_vv [m²/s²])."""
        return self._ppp, self._ppv, self._pvv

    def predict(self, acc: float, dt: float) -> None:
        """Propagate with measured acceleration ``acc`` [m/s²] over ``dt`` [s] (x⁺ = F x + G a)."""
        self.p += self.v * dt + 0.5 * acc * dt * dt
        self.v += acc * dt
        q2, d2 = self._q2, dt * dt
        ppp, ppv, pvv = self._ppp, self._ppv, self._pvv
        # F P Fᵀ + G q² Gᵀ with F = [[1, dt], [0, 1]], G = [dt²/2, dt]
        self._ppp = ppp + 2.0 * dt * ppv + d2 * pvv + 0.25 * d2 * d2 * q2
        self._ppv = ppv + dt * pvv + 0.5 * d2 * dt * q2
        self._pvv = pvv + d2 * q2

    def fuse_position(self, z: float) -> None:
        """Scalar update with a position observation z [m]."""
        ppp, ppv, pvv = self._ppp, self._ppv, self._pvv
        s = ppp + self._rp2
        kp, kv = ppp / s, ppv / s
        r = z - self.p
        self.p += kp * r
        self.v += kv * r
        self._ppp, self._ppv, self._pvv = (1.0 - kp) * ppp, (1.0 - kp) * ppv, pvv - kv * ppv

    def fuse_velocity(self, z: float) -> None:
        """Scalar update with a velocity observation z [m/s]."""
        ppp, ppv, pvv = self._ppp, self._ppv, self._pvv
        s = pvv + self._rv2
        kp, kv = ppv / s, pvv / s
        r = z - self.v
        self.p += kp * r
        self.v += kv * r
        self._ppp, self._ppv, self._pvv = ppp - kp * ppv, (1.0 - kv) * ppv, (1.0 - kv) * pvv


def rotate_frd_to_ned(q, x: float, y: float, z: float) -> tuple[float, float, float]:
    """R(q)·(x, y, z) for q = (w, x, y, z) FRD→NED."""
    w, a, b, c = q
    return ((1 - 2 * (b * b + c * c)) * x + 2 * (a * b - w * c) * y + 2 * (a * c + w * b) * z,
            2 * (a * b + w * c) * x + (1 - 2 * (a * a + c * c)) * y + 2 * (b * c - w * a) * z,
            2 * (a * c - w * b) * x + 2 * (b * c + w * a) * y + (1 - 2 * (a * a + b * b)) * z)


def is_due(t: float, last: float, period: float) -> bool:
    """A periodic event of ``period`` [s] last run at ``last`` is due at ``t`` (1 µs tolerance)."""
    return not math.isfinite(last) or t - last >= period - 1e-6
