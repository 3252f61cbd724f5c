"""Delivery mission: smooth takeoff (vertical first, then across) → the spiral → payload release → smooth descent to the pad.

World ENU, SI. Takeoff and landing are quintic (minimum-jerk) segments whose end conditions
match the spiral's position, velocity and acceleration, so the reference is C² at the joins.
"""

from __future__ import annotations

import numpy as np

from companion.trajectories.spiral import Spiral
from companion.types import Reference

__all__ = ["Mission", "Quintic", "make_trajectory"]


class Quintic:
    """Per-axis quintic from (p0, v0, a0) to (p1, v1, a1) over T [s] (minimum jerk)."""

    def __init__(self, p0, v0, a0, p1, v1, a1, T: float) -> None:
        self.T = float(T)
        T = self.T
        M = np.array([[T ** 3, T ** 4, T ** 5], [3 * T ** 2, 4 * T ** 3, 5 * T ** 4],
                      [6 * T, 12 * T ** 2, 20 * T ** 3]])
        self.coef = []
        for i in range(3):
            c0, c1, c2 = p0[i], v0[i], 0.5 * a0[i]
            rhs = np.array([p1[i] - (c0 + c1 * T + c2 * T * T), v1[i] - (c1 + 2 * c2 * T), a1[i] - 2 * c2])
            c3, c4, c5 = np.linalg.solve(M, rhs)
            self.coef.append((float(c0), float(c1), float(c2), float(c3), float(c4), float(c5)))

    def state(self, tau: float):
        """(p, v, a) float tuples at τ ∈ [0, T] [s] (clamped)."""
        tau = min(max(tau, 0.0), self.T)
        p, v, a = [], [], []
        for c0, c1, c2, c3, c4, c5 in self.coef:
            p.append(c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))))
            v.append(c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5))))
            a.append(2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5)))
        return tuple(p), tuple(v), tuple(a)


class _Takeoff:
    """Vertical first: z over [0, T], x/y over [f·T, T] (both quintic, matched to the spiral)."""

    def __init__(self, pad, p1, v1, a1, T: float, f: float = 0.4) -> None:
        self.T, self.t_xy = float(T), float(f) * float(T)
        self.z = Quintic(pad, (0, 0, 0), (0, 0, 0), p1, v1, a1, T)
        self.xy = Quintic(pad, (0, 0, 0), (0, 0, 0), p1, v1, a1, T - self.t_xy)
        self.pad = tuple(pad)

    def state(self, tau: float):
        pz, vz, az = self.z.state(tau)
        if tau < self.t_xy:
            return (self.pad[0], self.pad[1], pz[2]), (0.0, 0.0, vz[2]), (0.0, 0.0, az[2])
        pxy, vxy, axy = self.xy.state(tau - self.t_xy)
        return (pxy[0], pxy[1], pz[2]), (vxy[0], vxy[1], vz[2]), (axy[0], axy[1], az[2])


class Mission:
    """Takeoff (quintic) → spiral → land (quintic) → done, with a payload-release event.

    Parameters
    ----------
    start_p : tuple of float
        Pad position ENU [m] (the vehicle's position at the start).
    spiral : Spiral
        The spiral phase, already placed in time (its t0 = takeoff time).
    takeoff_time, land_time : float
        Segment lengths [s].
    payload_release : float
        Release time into the spiral [s]; negative: no release.
    """

    def __init__(self, start_p, spiral: Spiral, takeoff_time: float, land_time: float,
                 payload_release: float = -1.0) -> None:
        self.pad = tuple(float(x) for x in start_p)
        self.spiral = spiral
        self.t1 = spiral.t0
        self.t2 = spiral.duration
        self.t3 = self.t2 + float(land_time)
        self.duration = self.t3
        p0, v0, a0 = spiral.state(0.0)
        self.takeoff = _Takeoff(self.pad, p0, v0, a0, takeoff_time)
        pe, ve, ae = spiral.state(self.t2 - self.t1)
        self.land = Quintic(pe, ve, ae, self.pad, (0, 0, 0), (0, 0, 0), land_time)
        ev = [(0.0, "takeoff"), (self.t1, "spiral")]
        if payload_release >= 0.0 and self.t1 + payload_release < self.t2:
            ev.append((self.t1 + payload_release, "payload_release"))
        ev += [(self.t2, "land"), (self.t3, "done")]
        self.events = tuple(ev)
        self.yaw = spiral.yaw

    def phase(self, t: float) -> str:
        """"takeoff", "spiral", "land" or "done" at ``t`` [s]."""
        if t < self.t1:
            return "takeoff"
        if t < self.t2:
            return "spiral"
        if t < self.t3:
            return "land"
        return "done"

    def sample(self, t: float) -> Reference:
        """Reference at ``t`` [s]; the pad position after the landing."""
        if t < self.t1:
            p, v, a = self.takeoff.state(t)
        elif t < self.t2:
            p, v, a = self.spiral.state(t - self.t1)
        else:
            p, v, a = self.land.state(t - self.t2)
        return Reference(t=t, p=np.array(p), v=np.array(v), a=np.array(a), yaw=self.yaw)


def make_trajectory(cfg, start_p_enu, duration_s: float = 30.0):
    """Trajectory from a ``TrajectoryConfig`` (``[companion.trajectory]``).

    Parameters
    ----------
    cfg : companion.config.TrajectoryConfig
        kind "spiral" (center absolute, ENU) or "mission" (center relative to the pad, spiral
        starting ``takeoff_altitude`` above it).
    start_p_enu : array_like
        (3,) vehicle start position ENU [m] (the pad for a mission).
    duration_s : float
        Spiral length [s] (the scenario's ``run.duration_s``).
    """
    if cfg.kind == "spiral":
        return Spiral(cfg.radius, cfg.omega, cfg.climb_rate, cfg.center_enu, cfg.yaw, duration_s)
    if cfg.kind == "mission":
        sp = [float(x) for x in start_p_enu]
        c = (sp[0] + cfg.center_enu[0], sp[1] + cfg.center_enu[1],
             sp[2] + cfg.takeoff_altitude + cfg.center_enu[2])
        spiral = Spiral(cfg.radius, cfg.omega, cfg.climb_rate, c, cfg.yaw, duration_s,
                        t0=cfg.takeoff_time_s)
        return Mission(sp, spiral, cfg.takeoff_time_s, cfg.land_time_s, cfg.payload_release_s)
    raise ValueError(f"unknown trajectory kind {cfg.kind!r}; valid: spiral, mission")
