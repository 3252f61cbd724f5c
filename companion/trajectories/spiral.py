"""The paper's spiral (Section 5): x_d = r cos ωt + cx, y_d = r sin ωt + cy, z_d = climb·t + cz.

World ENU, SI, η_d constant. Paper values: r = 1 m, ω = 0.2 rad/s, climb 0.4 m/s, c = 0.
"""

from __future__ import annotations

import math

import numpy as np

from companion.types import Reference

__all__ = ["Spiral"]


class Spiral:
    """Helical reference with analytic velocity and acceleration.

    Parameters
    ----------
    radius : float
        r [m].
    omega : float
        ω [rad/s].
    climb_rate : float
        dz_d/dt [m/s].
    center : tuple of float
        (cx, cy, cz) [m], ENU.
    yaw : float
        η_d [rad].
    duration : float
        Spiral length [s]; after it the phase is "done" and the reference is held.
    t0 : float
        Time [s] at which the spiral starts (its own τ = t − t0).
    """

    def __init__(self, radius: float = 1.0, omega: float = 0.2, climb_rate: float = 0.4,
                 center=(0.0, 0.0, 0.0), yaw: float = 0.0, duration: float = 30.0, t0: float = 0.0) -> None:
        self.r, self.w, self.climb = float(radius), float(omega), float(climb_rate)
        self.c = tuple(float(x) for x in center)
        self.yaw = float(yaw)
        self.t0 = float(t0)
        self.duration = self.t0 + float(duration)
        self.events = ((self.t0, "spiral"), (self.duration, "done"))

    def state(self, tau: float) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                          tuple[float, float, float]]:
        """(p, v, a) at spiral time τ [s] as float tuples."""
        r, w = self.r, self.w
        c, s = math.cos(w * tau), math.sin(w * tau)
        cx, cy, cz = self.c
        return ((r * c + cx, r * s + cy, self.climb * tau + cz),
                (-r * w * s, r * w * c, self.climb),
                (-r * w * w * c, -r * w * w * s, 0.0))

    def sample(self, t: float) -> Reference:
        """Reference at ``t`` [s]; held (zero velocity) after ``duration``."""
        if t >= self.duration:
            p, _, _ = self.state(self.duration - self.t0)
            return Reference(t=t, p=np.array(p), v=np.zeros(3), a=np.zeros(3), yaw=self.yaw)
        p, v, a = self.state(max(t - self.t0, 0.0))
        return Reference(t=t, p=np.array(p), v=np.array(v), a=np.array(a), yaw=self.yaw)

    def phase(self, t: float) -> str:
        """"spiral" until ``duration``, then "done"."""
        return "spiral" if t < self.duration else "done"
