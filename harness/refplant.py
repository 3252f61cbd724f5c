"""A small reference plant: the paper's eq. 1 (DESIGN §6 corrections) with ideal actuators.

Used by ``harness.inprocess`` when ``sitl.vehicle`` is not available (``plant="reference"``) and
as an independent cross-check of the SITL's paper model. z-up (ENU/FLU) inside, NED/FRD at the
edge through ``mavlink_defs.frames``; fixed-step RK4. No rotor gyroscopic term (no rotors here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavlink_defs import frames

__all__ = ["ReferencePlant", "RefEstimate"]


@dataclass(frozen=True)
class RefEstimate:
    t: float
    p_ned: np.ndarray
    v_ned: np.ndarray
    q: np.ndarray
    omega_frd: np.ndarray
    accel_frd: np.ndarray
    on_ground: bool = False


class ReferencePlant:
    """Eq. 1 plant of the paper scenario (inertia ×1.5, drag ×1.25, δa, δb in N and N·m)."""

    def __init__(self, scenario, physics_rate_hz: float = 1000.0) -> None:
        veh = scenario.vehicle
        sit = scenario.sitl
        unc = sit.get("uncertainty", {})
        self.m = veh.mass * unc.get("mass", 1.0)
        ki = unc.get("inertia", 1.0)
        kd = unc.get("drag", 1.0)
        self.J = tuple(i * ki for i in veh.inertia)
        self.Phi = tuple(d * kd for d in veh.drag.linear)
        self.Phr = tuple(d * kd for d in veh.drag.rotational)
        self.dist = bool(sit.get("disturbance", {}).get("enabled", True))
        ini = sit.get("initial", {})
        p0 = ini.get("position_enu", [0.0, 0.0, 0.0])
        e0 = ini.get("euler_enu", [0.0, 0.0, 0.0])
        self.x = [float(p0[0]), float(p0[1]), float(p0[2]), 0.0, 0.0, 0.0,
                  float(e0[0]), float(e0[1]), float(e0[2]), 0.0, 0.0, 0.0]
        self.dt = 1.0 / physics_rate_hz
        self.t = 0.0
        self.g = 9.81

    def disturbance(self, t: float):
        """(δa ENU [N], δb FLU [N·m]) of Remark 10."""
        if not self.dist:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return ((0.8 * math.sin(t), 0.2 * math.cos(t) + 0.4 * math.sin(t), 2.1),
                (0.4 + 0.3 * math.sin(8 * t), 0.75, 1.8 + 0.35 * math.cos(40 * t)))

    def _f(self, t, x, T, tau):
        m, (Ix, Iy, Iz), g = self.m, self.J, self.g
        r, p, y = x[6], x[7], x[8]
        rd, pd, yd = x[9], x[10], x[11]
        (dax, day, daz), (dbr, dbp, dby) = self.disturbance(t)
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
        ax = (cr * sp * cy + sr * sy) * T / m - self.Phi[0] * x[3] / m + dax / m
        ay = (cr * sp * sy - sr * cy) * T / m - self.Phi[1] * x[4] / m + day / m
        az = cr * cp * T / m - g - self.Phi[2] * x[5] / m + daz / m
        rdd = pd * yd * (Iy - Iz) / Ix - self.Phr[0] * rd / Ix + (tau[0] + dbr) / Ix
        pdd = rd * yd * (Iz - Ix) / Iy - self.Phr[1] * pd / Iy + (tau[1] + dbp) / Iy
        ydd = rd * pd * (Ix - Iy) / Iz - self.Phr[2] * yd / Iz + (tau[2] + dby) / Iz
        return [x[3], x[4], x[5], ax, ay, az, rd, pd, yd, rdd, pdd, ydd]

    def step_wrench(self, thrust: float, torque_frd) -> None:
        """Apply thrust [N] (body +z FLU) and torque FRD [N·m] for one dt (RK4)."""
        tau = (float(torque_frd[0]), -float(torque_frd[1]), -float(torque_frd[2]))
        h, t, x = self.dt, self.t, self.x
        k1 = self._f(t, x, thrust, tau)
        k2 = self._f(t + h / 2, [a + h / 2 * b for a, b in zip(x, k1)], thrust, tau)
        k3 = self._f(t + h / 2, [a + h / 2 * b for a, b in zip(x, k2)], thrust, tau)
        k4 = self._f(t + h, [a + h * b for a, b in zip(x, k3)], thrust, tau)
        self.x = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        self.t = t + h

    def estimate(self) -> RefEstimate:
        x = self.x
        q_enu = frames.quat_from_euler(x[6:9])
        w = _body_rates(x[6], x[7], x[9], x[10], x[11])
        return RefEstimate(t=self.t, p_ned=frames.ned_from_enu(x[0:3]), v_ned=frames.ned_from_enu(x[3:6]),
                           q=frames.q_ned_frd_from_enu_flu(q_enu), omega_frd=frames.frd_from_flu(w),
                           accel_frd=np.zeros(3))

    def truth(self) -> dict:
        (dax, day, daz), (dbr, dbp, dby) = self.disturbance(self.t)
        return {"force_dist_enu": [dax, day, daz], "torque_dist_flu": [dbr, dbp, dby]}


def _body_rates(r, p, rd, pd, yd):
    sr, cr, sp, cp = math.sin(r), math.cos(r), math.sin(p), math.cos(p)
    return [rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd]
