"""Truth + seeded noise → what a PX4 EKF reports (position, velocity, attitude, rates, specific force).

White Gaussian noise with the scenario's declared standard deviations (``[sitl.sensors]``);
attitude noise is a small rotation δθ ~ N(0, σ²I) applied in the body frame, q ⊗ exp(δθ/2).
``noiseless = true`` returns the truth unchanged (and draws nothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Estimate", "SensorModel"]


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
        self._noise: list = []
        self._k = 0

    def _draw(self) -> list:
        k = self._k
        if k + 15 > len(self._noise):
            self._noise = self._rng.standard_normal(15 * self._BLOCK).tolist()
            k = 0
        self._k = k + 15
        return self._noise[k:k + 15]

    def measure(self, t: float, p, v, q, w, a, on_ground: bool) -> Estimate:
        """Truth tuples (p NED, v NED, q FRD→NED, ω FRD, specific force FRD) → ``Estimate``.

        The five arrays are views of one freshly allocated (16,) array (one allocation per call).
        """
        if self.noiseless:
            buf = np.array((*p, *v, *q, *w, *a), dtype=float)
        else:
            n = self._draw()
            sp, sv, sa, sg, sf = self._sp, self._sv, self._sa, self._sg, self._sf
            qw, qx, qy, qz = q
            ex, ey, ez = 0.5 * sa * n[6], 0.5 * sa * n[7], 0.5 * sa * n[8]
            # q ⊗ (1, δθ/2), then normalise (δθ ≪ 1)
            rw = qw - qx * ex - qy * ey - qz * ez
            rx = qw * ex + qx + qy * ez - qz * ey
            ry = qw * ey - qx * ez + qy + qz * ex
            rz = qw * ez + qx * ey - qy * ex + qz
            s = 1.0 / math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
            if rw < 0.0:
                s = -s
            buf = np.array((p[0] + sp * n[0], p[1] + sp * n[1], p[2] + sp * n[2],
                            v[0] + sv * n[3], v[1] + sv * n[4], v[2] + sv * n[5],
                            rw * s, rx * s, ry * s, rz * s,
                            w[0] + sg * n[9], w[1] + sg * n[10], w[2] + sg * n[11],
                            a[0] + sf * n[12], a[1] + sf * n[13], a[2] + sf * n[14]))
        return Estimate(t, buf[0:3], buf[3:6], buf[6:10], buf[10:13], buf[13:16], bool(on_ground))
