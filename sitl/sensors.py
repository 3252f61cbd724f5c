"""Truth + seeded noise → what a PX4 EKF reports (position, velocity, attitude, rates, specific force).

``model = "white"``: white Gaussian noise with the scenario's declared standard deviations
(``[sitl.sensors]``) on every step. ``model = "ekf2_sih"``: SIH's IMU and GNSS noise and an
EKF2-like position/velocity filter (``sitl.ekf_output``), updated at the IMU rate and held between.
Attitude noise (both models) is a small rotation δθ ~ N(0, σ²I) applied in the body frame,
q ⊗ exp(δθ/2). ``noiseless = true`` returns the truth unchanged (and draws nothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mavlink_defs.constants import STANDARD_GRAVITY
from mavlink_defs.frames import quat_multiply_f
from mavlink_defs.jit import njit
from sitl.ekf_output import (
    EKF2_PREDICT_S,
    AxisKalman,
    BaroBias,
    HeadingError,
    OutputPredictor,
    gnss_observation_std,
    is_due,
    rotate_frd_to_ned,
    tilt_quaternion,
)

__all__ = ["Estimate", "SensorModel", "white_estimate"]

_G_NED = (0.0, 0.0, STANDARD_GRAVITY)   # m/s², gravity in world NED


@dataclass(frozen=True, slots=True)
class Estimate:
    """EKF-like vehicle state, wire conventions (NED world, FRD body), SI units."""
    t: float              # [s] sim time since boot the state belongs to
    p_ned: NDArray        # (3,) [m]
    v_ned: NDArray        # (3,) [m/s]
    q: NDArray            # (4,) (w, x, y, z), FRD → NED
    omega_frd: NDArray    # (3,) [rad/s] body rates
    accel_frd: NDArray    # (3,) [m/s²] specific force (what an accelerometer measures; −g·z_body at rest)
    on_ground: bool       # truth-based contact (the FC land detector's input)


class SensorModel:
    """Adds the declared noise to truth.

    Parameters
    ----------
    cfg : sitl.config.Sensors
    rng : np.random.Generator, the sensors' own stream.
    """

    _BLOCK = 2048

    def __init__(self, cfg, rng: np.random.Generator) -> None:
        self.noiseless = bool(cfg.noiseless)
        self._sp = float(cfg.position_std)
        self._sv = float(cfg.velocity_std)
        self._sa = math.radians(cfg.attitude_std_deg)
        self._sg = float(cfg.gyro_std)
        self._sf = float(cfg.accel_std)
        self._rng = rng
        self._noise = np.zeros(0)
        self._k = 0
        self._std = np.array([self._sp, self._sv, self._sa, self._sg, self._sf])
        self._ekf = _Ekf2Sih(cfg) if cfg.model == "ekf2_sih" and not self.noiseless else None

    def _take(self, n: int) -> int:
        """Index of the next ``n`` N(0, 1) samples in ``self._noise`` (drawn in blocks, same stream)."""
        k = self._k
        if k + n > len(self._noise):
            self._noise = self._rng.standard_normal(15 * self._BLOCK)
            k = 0
        self._k = k + n
        return k

    def _draw(self, n: int = 15) -> list:
        k = self._take(n)
        return self._noise[k:k + n].tolist()

    def measure(self, t: float, p, v, q, w, a, on_ground: bool) -> Estimate:
        """Truth tuples (p NED, v NED, q FRD→NED, ω FRD, specific force FRD) → ``Estimate``.

        The five arrays are views of one freshly allocated (16,) array (one allocation per call).
        ``Estimate.t`` is the time of the sample it holds (``ekf2_sih``: the last IMU sample).
        """
        if self.noiseless:
            buf = np.array((*p, *v, *q, *w, *a), dtype=float)
        elif self._ekf is not None:
            buf = self._ekf.measure(t, p, v, q, w, a, self._draw)
            t = self._ekf.t_sample          # a held estimate keeps its sample's time (new sample ⇔ new t)
        else:
            k = self._take(15)
            buf = white_estimate(tuple(p), tuple(v), tuple(q), tuple(w), tuple(a), self._noise, k, self._std)
        return Estimate(t, buf[0:3], buf[3:6], buf[6:10], buf[10:13], buf[13:16], bool(on_ground))


class _Ekf2Sih:
    """SIH IMU + GNSS noise through an EKF2-like filter (``sitl.ekf_output``); output held between IMU samples."""

    def __init__(self, cfg) -> None:
        self._imu_dt = 1.0 / cfg.imu_rate_hz
        self._gps_dt = 1.0 / cfg.gps_rate_hz
        self._sg, self._sa = cfg.imu_gyro_std_frd, cfg.imu_accel_std_frd
        self._sgp, self._sgv = cfg.gps_position_std_ned, cfg.gps_velocity_std_ned
        self._rp, self._rv = gnss_observation_std(*cfg.gps_accuracy, cfg.ekf_gps_p_noise, cfg.ekf_gps_v_noise)
        self._qa, self._qg = cfg.ekf_acc_noise, cfg.ekf_gyr_noise
        self._tilt = [0.0, 0.0]     # world-frame tilt error of the attitude estimate (rotation vector x, y) [rad]
        self._gb = [0.0, 0.0]       # EKF2's gyro-bias estimate, body x, y [rad/s] (ekf_gyr_bias_init > 0)
        self._gbias = (cfg.ekf_gyr_bias_init, cfg.ekf_gyr_bias_noise, cfg.ekf_gyr_bias_lim)
        self._preflight = cfg.ekf_preflight_s
        self._satt = math.radians(cfg.attitude_std_deg)
        self._hdg = (HeadingError(cfg.ekf_heading_std, cfg.ekf_heading_tau, cfg.ekf_heading_smooth_s)
                     if cfg.ekf_heading_std > 0.0 else None)
        self._yq = (1.0, 0.0, 0.0, 0.0)   # heading-error rotation (world z) of the attitude estimate
        self._bb = BaroBias(cfg.ekf_baro_bias_nsd, cfg.ekf_baro_noise ** 2) if cfg.baro_rate_hz > 0.0 else None
        self._baro = (1.0 / cfg.baro_rate_hz if cfg.baro_rate_hz > 0.0 else math.inf, cfg.baro_std,
                      cfg.ekf_baro_noise ** 2)     # period [s], noise σ [m], EKF2 variance [m²]
        self._t_baro = math.nan
        self._kf: list[AxisKalman] = []   # N, E, D
        self._op: list[OutputPredictor] = []
        self._tau = (cfg.ekf_tau_vel, cfg.ekf_tau_pos)
        self._t_ekf = -math.inf
        self._t_imu = self._t_gps = -math.inf
        self._out: np.ndarray | None = None

    @property
    def t_sample(self) -> float:
        """Time [s] of the IMU sample the current output belongs to."""
        return self._t_imu

    def measure(self, t, p, v, q, w, a, draw) -> np.ndarray:
        """The (16,) estimate buffer (p, v, q, ω, f) at ``t`` [s]; ``draw(n)`` gives n N(0, 1) samples."""
        if self._out is not None and not is_due(t, self._t_imu, self._imu_dt):
            return self._out.copy()
        dt = self._imu_dt if not math.isfinite(self._t_imu) else t - self._t_imu
        self._t_imu = t
        n = draw(9)
        sg, sa = self._sg, self._sa
        ng = (sg[0] * n[0], sg[1] * n[1], sg[2] * n[2])
        gyro = (w[0] + ng[0], w[1] + ng[1], w[2] + ng[2])
        acc = (a[0] + sa[0] * n[3], a[1] + sa[1] * n[4], a[2] + sa[2] * n[5])
        if not self._kf:
            gyr = (self._qg, self._qg, 0.0)       # tilt couples into N and E only
            gbi, gbn, _ = self._gbias
            gb = (gbi, gbi, 0.0)
            self._kf = [AxisKalman(self._qa, self._rp[i], self._rv[i], gyr[i], p[i], v[i], EKF2_PREDICT_S, gb[i], gbn)
                        for i in range(3)]
            self._op = [OutputPredictor(*self._tau, EKF2_PREDICT_S, p[i], v[i]) for i in range(3)]
            for kf in self._kf:
                kf.warm_up(self._preflight, self._imu_dt, self._gps_dt)
        else:
            # the attitude estimate integrates the gyro noise less its bias estimate: world-frame tilt
            # error grows by R(q)·(n_g − b̂)·dt
            gw = rotate_frd_to_ned(q, ng[0] - self._gb[0], ng[1] - self._gb[1], ng[2])
            self._tilt[0] += gw[0] * dt
            self._tilt[1] += gw[1] * dt
        if self._hdg is not None:
            self._yq = HeadingError.yaw_quaternion(self._hdg.step(dt, draw(1)[0]))
        q_est = quat_multiply_f(*self._yq, *quat_multiply_f(*tilt_quaternion(*self._tilt), *q))
        an = rotate_frd_to_ned(q_est, *acc)
        for i, g in enumerate(_G_NED):
            self._op[i].predict(an[i] + g - self._kf[i].e, dt)
            self._kf[i].predict(an[i] + g, dt)
        if is_due(t, self._t_gps, self._gps_dt):
            self._fuse_gnss(t, q, p, v, draw(6))
            q_est = quat_multiply_f(*self._yq, *quat_multiply_f(*tilt_quaternion(*self._tilt), *q))
        if self._bb is not None and is_due(t, self._t_baro, self._baro[0]):
            self._fuse_baro(t, p[2], draw(1)[0])
        if is_due(t, self._t_ekf, EKF2_PREDICT_S):
            if self._bb is not None:
                self._bb.predict(t - self._t_ekf if math.isfinite(self._t_ekf) else EKF2_PREDICT_S)
            self._t_ekf = t
            for kf, op in zip(self._kf, self._op):
                op.correct(kf.p, kf.v)
        qn = _perturb(q_est, self._satt, n[6], n[7], n[8])
        op = self._op
        self._out = np.array((op[0].p, op[1].p, op[2].p, op[0].v, op[1].v, op[2].v, *qn, *gyro, *acc))
        return self._out.copy()

    def _fuse_baro(self, t: float, d_true: float, n: float) -> None:
        """One baro sample (down [m] = truth + σ·n) into the down axis, as EKF2 with GNSS as height reference."""
        first = not math.isfinite(self._t_baro)
        self._t_baro = t
        kf, bb, (_, sb, r2) = self._kf[2], self._bb, self._baro
        z = d_true + sb * n
        if first:
            bb.set(z - kf.p)                  # EKF2: bias = baro − estimated height when baro starts
        obs, var = z - bb.b, r2 + bb.var      # innovation from the bias before this sample
        bb.fuse(z - kf.p, r2 + kf.covariance[0, 0])
        kf.fuse_position(obs, var)

    def _fuse_gnss(self, t, q, p, v, m) -> None:
        """Fuse one GNSS sample (noise ``m``, 6 N(0, 1)); move the estimated tilt into the attitude error
        and the estimated gyro-bias error into the bias estimate."""
        self._t_gps = t
        for i, kf in enumerate(self._kf):
            kf.fuse_position(p[i] + self._sgp[i] * m[i])
            kf.fuse_velocity(v[i] + self._sgv[i] * m[3 + i])
        g = STANDARD_GRAVITY
        e_n, e_e = self._kf[0].take_tilt(), self._kf[1].take_tilt()   # e = (−g δ_y, g δ_x)
        self._tilt[0] -= e_e / g
        self._tilt[1] += e_n / g
        if self._gbias[0] > 0.0:
            self._take_gyro_bias(q)

    def _take_gyro_bias(self, q) -> None:
        """Move c = (g·δb_y, −g·δb_x) (world) into the body-frame gyro-bias estimate, limited to
        EKF2_GYR_B_LIM (``Ekf::constrainStates``)."""
        g, lim = STANDARD_GRAVITY, self._gbias[2]
        c_n, c_e = self._kf[0].take_bias(), self._kf[1].take_bias()
        qi = (q[0], -q[1], -q[2], -q[3])
        bx, by, _ = rotate_frd_to_ned(qi, c_e / g, -c_n / g, 0.0)     # world correction → body
        self._gb[0] = min(max(self._gb[0] + bx, -lim), lim)
        self._gb[1] = min(max(self._gb[1] + by, -lim), lim)


@njit
def _perturb(q: tuple, sa: float, n0: float, n1: float, n2: float) -> tuple[float, float, float, float]:
    """q ⊗ (1, δθ/2) normalised, δθ = sa·n [rad], w ≥ 0."""
    qw, qx, qy, qz = q
    ex, ey, ez = 0.5 * sa * n0, 0.5 * sa * n1, 0.5 * sa * n2
    rw = qw - qx * ex - qy * ey - qz * ez
    rx = qw * ex + qx + qy * ez - qz * ey
    ry = qw * ey - qx * ez + qy + qz * ex
    rz = qw * ez + qx * ey - qy * ex + qz
    s = 1.0 / math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    if rw < 0.0:
        s = -s
    return rw * s, rx * s, ry * s, rz * s


@njit
def white_estimate(p: tuple, v: tuple, q: tuple, w: tuple, a: tuple, noise: np.ndarray, k: int,
                   std: np.ndarray) -> np.ndarray:
    """The ``white`` model's (16,) estimate (p, v, q, ω, f): truth + σ·n, n = ``noise[k:k + 15]``.

    ``std`` = (σ_p [m], σ_v [m/s], σ_att [rad], σ_gyro [rad/s], σ_accel [m/s²]); truth in wire
    frames (NED, FRD, q FRD→NED).
    """
    n = noise[k:k + 15]
    sp, sv, sa, sg, sf = std[0], std[1], std[2], std[3], std[4]
    out = np.empty(16)
    for i in range(3):
        out[i] = p[i] + sp * n[i]
        out[3 + i] = v[i] + sv * n[3 + i]
        out[10 + i] = w[i] + sg * n[9 + i]
        out[13 + i] = a[i] + sf * n[12 + i]
    out[6], out[7], out[8], out[9] = _perturb(q, sa, n[6], n[7], n[8])
    return out
