"""EKF2-like estimator output on SIH-like sensors: what PX4 streams in ODOMETRY when flying SIH.

Structure (PX4 at 02e73e3b):

- IMU at ``imu_rate_hz`` (SIH's loop rate): gyro = ω + n_g, accelerometer = f + n_a, white, per body
  axis, σ as ``Sih::reconstruct_sensors_signals`` draws them when armed
  (``src/modules/simulation/simulator_sih/sih.cpp``: accel 0.5, 1.7, 1.4 m/s², gyro 0.14, 0.07, 0.03 rad/s).
- GNSS at ``gps_rate_hz`` (``SensorGpsSim``: 125 ms, position noise 0.2, 0.2, 0.5 m N/E/D, velocity
  noise 0.06, 0.077, 0.158 m/s; it reports h_acc 0.9 m, v_acc 1.78 m, s_acc 0.4 m/s).
- Position/velocity: per NED axis a Kalman filter driven by the measured acceleration, rotated by
  the *estimated* attitude (process noise EKF2_ACC_NOISE), corrected by each GNSS sample with
  EKF2's observation noise:
  position σ = max(h_acc, EKF2_GPS_P_NOISE) (height max(v_acc, 1.5·EKF2_GPS_P_NOISE)), velocity
  σ = max(s_acc, EKF2_GPS_V_NOISE) (``gps_control.cpp``, ``gnss_height_control.cpp``). This is the
  translational part of EKF2 with its output predictor (no fusion-horizon delay: the airframe sets
  EKF2_GPS_DELAY 0). Process noise enters as EKF2 applies it, σ² dt² per prediction of EKF2_PREDICT_US
  (``covariance.cpp``), not per IMU sample.
- Tilt: the estimated attitude integrates the noisy gyro, so it carries a tilt error δ (world-frame
  rotation vector) that makes the measured acceleration rotate by δ: e = (−g δ_y, g δ_x) [m/s²] in
  N, E. With GNSS in use EKF2 does not fuse gravity (``gravity_fusion.cpp``:
  ``!isHorizontalAidingActive()``), so tilt is observed only through velocity: the N and E filters
  carry e as a third state (random walk with EKF2_GYR_NOISE · g) and each fusion feeds the
  estimated e back into δ and resets it (error-state form).
- Gyro bias (``ekf_gyr_bias_init`` > 0): EKF2's gyro_bias states (EKF2_GBIAS_INIT, EKF2_GYR_B_NOISE,
  EKF2_GYR_B_LIM; ``covariance.cpp``, ``ekf_helper.cpp`` ``updateIMUBiasInhibit``: learned in flight).
  SIH's gyro has no bias, but its white noise walks the tilt, and the filter reads part of that walk
  as bias: the N and E filters carry c = ė [m/s³] as a fourth state, moved after each fusion into a
  body-frame bias estimate b̂ (limited to EKF2_GYR_B_LIM) that the attitude integration subtracts.
  The covariance of c is kept per world axis (exact while the heading holds, as in the spiral).
  Accelerometer-bias states are not modelled: SIH's accelerometer has no bias either, and in level
  flight a horizontal accelerometer bias enters the velocity exactly as the tilt does (only their sum
  is observable), so they add nothing the tilt state does not already carry.
- Start: EKF2 runs from boot and the reference flights arm about 7 s later, so ``ekf_preflight_s``
  warms the covariance up at rest before the first sample (``AxisKalman.warm_up``).
- Height: with ``baro_rate_hz`` > 0, SIH's barometer (``SensorBaroSim``: 20 Hz, 1 Pa white, no
  drift) is fused into the down axis as EKF2 does with EKF2_HGT_REF 1 (GNSS) and EKF2_BARO_CTRL 1
  (``baro_height_control.cpp``): observation baro − b with variance EKF2_BARO_NOISE² + var(b), the
  baro bias b estimated by ``BaroBias`` (EKF2's ``BiasEstimator``) from baro − estimated height.
  EKF2 takes the bias-corrected baro as an independent measurement, so the estimate holds its own
  low-frequency height error longer: the height bias PX4's estimate shows against SIH's truth.
- Heading: ``HeadingError``, a smoothed Gauss–Markov error ψ about world down (estimate =
  R_z(ψ) · truth). EKF2 (EKF2_MAG_TYPE 0: 3-axis fusion in air) corrects heading slowly toward
  its *estimated* earth field, whose states random-walk (EKF2_MAG_E_NOISE, EKF2_MAG_B_NOISE)
  against SIH's white-noise magnetometer (``SensorMagSim``: truth + 0.02/0.02/0.03 G): the
  heading error is a bounded, smooth, slowly mean-reverting wander; σ and the time constants are
  the scenario's, fitted to the recorded PX4 reference (EKF2 yaw − SIH truth yaw).
- Output: EKF2's output predictor (``output_predictor.cpp``): output states propagated with the
  IMU at its rate, pulled toward the filter's states at each EKF update (EKF2_PREDICT_US) by a
  complementary filter with EKF2_TAU_VEL / EKF2_TAU_POS (PD plus a small integral), so GNSS
  corrections reach ODOMETRY smoothed over ≈ 0.25 s; updated at the IMU rate and held in between.

Frames: NED world, FRD body, SI units.
"""

from __future__ import annotations

import math

import numpy as np

from mavlink_defs.constants import STANDARD_GRAVITY

__all__ = ["EKF2_PREDICT_S", "AxisKalman", "BaroBias", "HeadingError", "OutputPredictor", "gnss_observation_std", "is_due",
           "rotate_frd_to_ned", "tilt_quaternion"]

EKF2_PREDICT_S = 0.01   # s, EKF2_PREDICT_US default 10000 (ekf2/module.yaml): the period EKF2_GYR_NOISE applies to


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
    """One NED axis: states (p [m], v [m/s], e [m/s²][, c [m/s³]]), e the acceleration error from the tilt estimate.

    v̇ = a_meas − e; e is a random walk of density (g · gyro_noise)² (EKF2_GYR_NOISE as rad/s per
    EKF prediction, as EKF2 models it); ``gyro_noise = 0`` (vertical axis) keeps e at 0. With
    ``gyro_bias_init`` > 0 a fourth state c = ė [m/s³] is the tilt rate the gyro-bias error drives
    (g · δb_gyro, EKF2's gyro_bias states: initial σ EKF2_GBIAS_INIT, process noise EKF2_GYR_B_NOISE
    added while var < EKF2_GYR_NOISE², ``covariance.cpp`` ``predictCovariance``). After each fusion
    the caller moves ``e`` into the attitude (``take_tilt``) and ``c`` into its gyro-bias estimate
    (``take_bias``); the states restart at 0 with their covariance kept (error-state reset).

    Process noise as EKF2 applies it (``covariance.cpp``, ``PredictCovariance`` of
    ``python/ekf_derivation/derivation.py``): σ² · dt² per prediction of dt = EKF2_PREDICT_US for
    the acceleration (EKF2_ACC_NOISE, into v), the gyro (into e) and the gyro bias (into c), i.e. a
    variance rate σ² · ``predict_dt`` whatever rate ``predict`` is called at.

    Parameters
    ----------
    acc_noise : float
        Process noise: σ of the acceleration input [m/s²] (EKF2_ACC_NOISE).
    pos_std, vel_std : float
        Observation σ of position [m] and velocity [m/s] (``gnss_observation_std``).
    gyro_noise : float
        EKF2_GYR_NOISE [rad/s]. ``predict_dt`` [s]: EKF2's prediction period (EKF2_PREDICT_US).
    p0, v0 : float
        Initial state; the initial covariance is the observation variance.
    gyro_bias_init, gyro_bias_noise : float
        EKF2_GBIAS_INIT [rad/s] (0: no gyro-bias state) and EKF2_GYR_B_NOISE [rad/s²].
    """

    __slots__ = ("_P", "_F", "_q2", "_qe2", "_qc2", "_ce2", "_rp2", "_rv2", "_n", "c", "e", "p", "v")

    def __init__(self, acc_noise: float, pos_std: float, vel_std: float, gyro_noise: float = 0.0, p0: float = 0.0,
                 v0: float = 0.0, predict_dt: float = EKF2_PREDICT_S, gyro_bias_init: float = 0.0,
                 gyro_bias_noise: float = 0.0) -> None:
        g, pdt = STANDARD_GRAVITY, float(predict_dt)
        self.p, self.v, self.e, self.c = float(p0), float(v0), 0.0, 0.0
        self._q2 = float(acc_noise) ** 2 * pdt              # m²/s³: velocity variance per second of prediction
        self._qe2 = (g * float(gyro_noise)) ** 2 * pdt      # per second of prediction
        self._qc2 = (g * float(gyro_bias_noise)) ** 2 * pdt
        self._ce2 = (g * float(gyro_noise)) ** 2            # c's variance below which EKF2 adds its process noise
        self._rp2, self._rv2 = float(pos_std) ** 2, float(vel_std) ** 2
        self._n = 4 if gyro_bias_init > 0.0 else 3
        diag = [self._rp2, self._rv2, self._qe2 * 100.0, (g * float(gyro_bias_init)) ** 2][:self._n]
        self._P = np.diag(diag)
        self._F = np.eye(self._n)

    @property
    def covariance(self):
        """The (n, n) covariance of (p, v, e[, c])."""
        return self._P.copy()

    def predict(self, acc: float, dt: float) -> None:
        """Propagate with measured acceleration ``acc`` [m/s²] over ``dt`` [s] (x⁺ = F x + G a)."""
        a = acc - self.e
        self.p += self.v * dt + 0.5 * a * dt * dt
        self.v += a * dt
        self.e += self.c * dt
        F = self._F
        F[0, 1], F[0, 2], F[1, 2] = dt, -0.5 * dt * dt, -dt
        if self._n == 4:
            F[2, 3], F[1, 3], F[0, 3] = dt, -0.5 * dt * dt, -dt * dt * dt / 6.0
        P = F @ self._P @ F.T
        P[0, 0] += self._q2 * dt * dt * dt * 0.25
        P[0, 1] += self._q2 * dt * dt * 0.5
        P[1, 0] = P[0, 1]
        P[1, 1] += self._q2 * dt
        P[2, 2] += self._qe2 * dt
        if self._n == 4 and P[3, 3] < self._ce2:
            P[3, 3] += self._qc2 * dt
        self._P = P

    def _fuse(self, idx: int, z: float, r2: float) -> None:
        P = self._P
        s = P[idx, idx] + r2
        k = P[:, idx] / s
        innov = z - (self.p, self.v)[idx]
        self.p += float(k[0]) * innov
        self.v += float(k[1]) * innov
        self.e += float(k[2]) * innov
        if self._n == 4:
            self.c += float(k[3]) * innov
        self._P = P - np.outer(k, P[idx, :])

    def fuse_position(self, z: float, var: float | None = None) -> None:
        """Scalar update with a position observation z [m] (variance ``var`` [m²], default the GNSS one)."""
        self._fuse(0, z, self._rp2 if var is None else float(var))

    def fuse_velocity(self, z: float) -> None:
        """Scalar update with a velocity observation z [m/s]."""
        self._fuse(1, z, self._rv2)

    def warm_up(self, seconds: float, dt: float, fuse_dt: float) -> None:
        """The covariance after ``seconds`` [s] at rest before the first sample (EKF2 runs from boot):
        predicted every ``dt`` [s], fused with position and velocity every ``fuse_dt`` [s] at zero
        innovation, so the state (p, v, e, c) is left as it was."""
        p, v = self.p, self.v
        every = max(1, round(fuse_dt / dt))
        for k in range(round(seconds / dt)):
            self.predict(0.0, dt)
            if k % every == 0:
                self.fuse_position(self.p)
                self.fuse_velocity(self.v)
        self.p, self.v = p, v

    def take_tilt(self) -> float:
        """The estimated acceleration error [m/s²], moved out of the filter (state reset to 0)."""
        e, self.e = self.e, 0.0
        return e

    def take_bias(self) -> float:
        """The estimated tilt rate of the gyro-bias error [m/s³], moved out of the filter (reset to 0)."""
        c, self.c = self.c, 0.0
        return c


class OutputPredictor:
    """EKF2's output complementary filter for one axis: (p [m], v [m/s]) tracking the filter's states.

    Parameters
    ----------
    tau_vel, tau_pos : float
        EKF2_TAU_VEL, EKF2_TAU_POS [s]. ``ekf_dt`` [s]: the EKF update period (EKF2_PREDICT_US).
    p0, v0 : float
        Initial output state.
    """

    __slots__ = ("p", "v", "_gv", "_gp", "_iv", "_ip")

    def __init__(self, tau_vel: float, tau_pos: float, ekf_dt: float = EKF2_PREDICT_S, p0: float = 0.0,
                 v0: float = 0.0) -> None:
        self.p, self.v = float(p0), float(v0)
        self._gv = ekf_dt / min(max(tau_vel, ekf_dt), 10.0)
        self._gp = ekf_dt / min(max(tau_pos, ekf_dt), 10.0)
        self._iv = self._ip = 0.0

    def predict(self, acc: float, dt: float) -> None:
        """Propagate with the (corrected) measured acceleration [m/s²] over ``dt`` [s]."""
        self.p += self.v * dt + 0.5 * acc * dt * dt
        self.v += acc * dt

    def correct(self, p_ekf: float, v_ekf: float) -> None:
        """One EKF update: pull toward the filter's (p, v) (``OutputPredictor::correctOutputStates``)."""
        ev, ep = v_ekf - self.v, p_ekf - self.p
        self._iv += ev
        self._ip += ep
        self.v += ev * self._gv + self._iv * self._gv * self._gv * 0.1
        self.p += ep * self._gp + self._ip * self._gp * self._gp * 0.1


def tilt_quaternion(dx: float, dy: float) -> tuple[float, float, float, float]:
    """Unit quaternion of the small world-frame rotation vector (dx, dy, 0) [rad]."""
    a = math.hypot(dx, dy)
    if a < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), dx * s, dy * s, 0.0)


def rotate_frd_to_ned(q, x: float, y: float, z: float) -> tuple[float, float, float]:
    """R(q)·(x, y, z) for q = (w, x, y, z) FRD→NED."""
    w, a, b, c = q
    return ((1 - 2 * (b * b + c * c)) * x + 2 * (a * b - w * c) * y + 2 * (a * c + w * b) * z,
            2 * (a * b + w * c) * x + (1 - 2 * (a * a + c * c)) * y + 2 * (b * c - w * a) * z,
            2 * (a * c - w * b) * x + 2 * (b * c + w * a) * y + (1 - 2 * (a * a + b * b)) * z)


def is_due(t: float, last: float, period: float) -> bool:
    """A periodic event of ``period`` [s] last run at ``last`` is due at ``t`` (1 µs tolerance)."""
    return not math.isfinite(last) or t - last >= period - 1e-6


class HeadingError:
    """EKF2's heading error ψ [rad] about world down (NED z): a Gauss–Markov wander, smoothed.

    x⁺ = φx + σ_x√(1−φ²)·n with φ = exp(−dt/τ) (the wander of the heading EKF2's magnetometer
    fusion corrects toward), then ψ⁺ = ψ + α(x − ψ), α = dt/(dt + τ_s) (that correction's time
    constant). σ_x = std·√((τ + τ_s)/τ), so ψ is stationary with standard deviation ``std``; with
    τ_s > 0 it is smooth (its increments grow linearly with the lag, as EKF2's do), τ_s = 0 gives
    the plain first-order process. The first ``step`` starts x = ψ = std·n. The estimate's attitude
    is ``yaw_quaternion(ψ) ⊗ q`` (yaw_est = yaw_true + ψ).

    Parameters
    ----------
    std : float
        Stationary σ of ψ [rad].
    tau, smooth_s : float
        Correlation time τ of the wander [s] and smoothing time constant τ_s [s] (≥ 0).
    """

    __slots__ = ("_std", "_sx", "_tau", "_ts", "_x", "value")

    def __init__(self, std: float, tau: float, smooth_s: float = 0.0) -> None:
        self._std, self._tau, self._ts = float(std), max(float(tau), 1e-6), max(float(smooth_s), 0.0)
        self._sx = self._std * math.sqrt((self._tau + self._ts) / self._tau)
        self._x = self.value = math.nan

    def step(self, dt: float, n: float) -> float:
        """Advance by ``dt`` [s] with one N(0, 1) sample ``n``; returns ψ [rad]."""
        if not math.isfinite(self.value):
            self._x = self.value = self._std * n
            return self.value
        dt = max(dt, 0.0)
        phi = math.exp(-dt / self._tau)
        self._x = phi * self._x + self._sx * math.sqrt(1.0 - phi * phi) * n
        self.value += dt / (dt + self._ts) * (self._x - self.value) if dt + self._ts > 0.0 else 0.0
        return self.value

    @staticmethod
    def yaw_quaternion(psi: float) -> tuple[float, float, float, float]:
        """Unit quaternion of a rotation by ``psi`` [rad] about world z (NED down)."""
        return (math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi))


class BaroBias:
    """EKF2's baro height bias estimator (``EKF/bias_estimator/bias_estimator.cpp``), one state b [m].

    b = baro − height, in whatever vertical convention the caller uses. ``predict`` adds
    nsd²·dt to var(b) (× 1000 while an offset is detected: the innovations' low-passed signed test
    ratio beyond 0.2, or one sign for longer than 10 s of EKF time), ``fuse`` is a scalar update
    gated at 3σ. ``set`` initialises b keeping var(b) (EKF2's ``setBias``).

    Parameters
    ----------
    nsd : float
        Process noise density [m/s/√Hz] (EKF2 ``baro_bias_nsd`` 0.13, ``EKF/common.h``).
    var_max : float
        Upper limit of var(b) [m²] (EKF2: the baro measurement variance, EKF2_BARO_NOISE²).
    """

    _GATE = 3.0             # innovation gate [σ] (BiasEstimator::_gate_size)
    _MONITOR_S = 10.0       # s, innovation-sequence monitoring time constant
    _BOOST = 1.0e3          # process-noise boost while an offset is detected

    __slots__ = ("_dt", "_pos_s", "_neg_s", "_psd", "_ratio_lpf", "_var_max", "b", "var")

    def __init__(self, nsd: float, var_max: float) -> None:
        self._psd, self._var_max = float(nsd) ** 2, max(1e-4, float(var_max))
        self.b, self.var = 0.0, 0.1         # m, m² (EKF2's initial state and variance)
        self._dt = EKF2_PREDICT_S
        self._ratio_lpf = self._pos_s = self._neg_s = 0.0

    def _offset(self) -> bool:
        return abs(self._ratio_lpf) > 0.2 or max(self._pos_s, self._neg_s) > self._MONITOR_S

    def set(self, b: float) -> None:
        """Set the bias [m] (variance kept)."""
        self.b = float(b)

    def predict(self, dt: float) -> None:
        """One EKF update of ``dt`` [s]: grow var(b)."""
        self._dt = dt
        self.var = min(max(self.var + self._psd * dt * (self._BOOST if self._offset() else 1.0), 1e-8), self._var_max)

    def fuse(self, z: float, r2: float) -> None:
        """Observation z = baro − height [m] of variance ``r2`` [m²] (baro noise + height variance)."""
        iv = self.var + max(1e-4, r2)
        innov = z - self.b
        ratio = innov * innov / (self._GATE * self._GATE * iv)
        if ratio < 1.0:
            k = self.var / iv
            self.b += k * innov
            self.var = min(max(self.var - k * self.var, 1e-8), self._var_max)
        a = self._dt / (self._dt + self._MONITOR_S)   # EKF2 sets its low-pass with the predict dt
        self._ratio_lpf += a * (math.copysign(min(ratio, 1.0), innov) - self._ratio_lpf)
        if innov > 0.0:
            self._pos_s, self._neg_s = 0.0, self._neg_s + self._dt
        else:
            self._neg_s, self._pos_s = 0.0, self._pos_s + self._dt
