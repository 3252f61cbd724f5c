"""Ideal actuators (paper vehicle): each rotor makes exactly the thrust the FC commands, no lag.

The FC's allocation (``sitl.fc.allocation``, unbounded for ideal actuators) turns the commanded
wrench into rotor thrusts f_i = u_i · f_ref (f_ref = thrust_max / n); applying them through the
same geometry gives back the commanded wrench, so the commanded wrench is applied as is
(DESIGN §4), for any layout. Thrusts are not clipped (a rotor may "pull"): the paper's ideal
actuators have no limits. Each rotor's reaction torque is (b/k) f_i with the plant's true b/k.

Rotor speeds are still needed for the gyroscopic term and telemetry: Θ_i² = f_i / k clipped to
[0, omega_max²] (DESIGN §6, eqs. 2–5 inverted and clipped).
"""

from __future__ import annotations

import math
from typing import Sequence

from mavlink_defs import geometry

__all__ = ["IdealActuators"]


class IdealActuators:
    """Per-rotor thrust commands → SI wrench, applied as commanded.

    Parameters
    ----------
    rotors_true : sequence of ``Rotor``, the plant's rotors (true k, b).
    thrust_max : float [N], the vehicle's msg-139 thrust limit (f_ref = thrust_max / n).
    rotor_inertia : float [kg·m²] I_r.
    omega_max : float [rad/s], clip of the inverted rotor speeds (inf: none).

    Attributes (after ``update``)
    ----------
    thrust, tx, ty, tz : the applied wrench (FRD), h_rotor : rotor momentum along FRD z [N·m·s],
    rotor_omega : (n,) [rad/s], motor_cmd : (n,) each rotor's thrust / f_ref, clipped to 0..1.
    """

    def __init__(self, *, rotors_true: Sequence, thrust_max: float, rotor_inertia: float,
                 omega_max: float = math.inf) -> None:
        self.n = len(rotors_true)
        self._B = [tuple(c) for c in geometry.thrust_effectiveness(rotors_true).T.tolist()]
        self._k = [r.k for r in rotors_true]
        self._spin = [geometry.spin_sign(r.spin) for r in rotors_true]
        self._fref = float(thrust_max) / self.n
        self._ir = float(rotor_inertia)
        self._wmax2 = float(omega_max) ** 2
        self.thrust = self.tx = self.ty = self.tz = self.h_rotor = 0.0
        self.rotor_omega: tuple[float, ...] = (0.0,) * self.n
        self.motor_cmd: tuple[float, ...] = (0.0,) * self.n
        self.saturated = False
        self._last: tuple | None = None

    def update(self, u: Sequence[float], armed: bool) -> None:
        """Apply rotor thrust commands u (n,) [f_ref units], finite, not clipped."""
        key = (tuple(u), armed)
        if key == self._last:
            return
        self._last = key
        n = self.n
        if not armed:
            self.thrust = self.tx = self.ty = self.tz = self.h_rotor = 0.0
            self.rotor_omega = self.motor_cmd = (0.0,) * n
            return
        fr = self._fref
        T = tx = ty = tz = h = 0.0
        om = []
        for (bx, by, bz, bt), x, k, sp in zip(self._B, u, self._k, self._spin):
            f = x * fr
            tx += bx * f
            ty += by * f
            tz += bz * f
            T += bt * f
            w = math.sqrt(min(max(f / k, 0.0), self._wmax2))
            om.append(w)
            h -= sp * w                                  # counter-clockwise spins about −z FRD
        self.thrust, self.tx, self.ty, self.tz = T, tx, ty, tz
        self.h_rotor = self._ir * h
        self.rotor_omega = tuple(om)
        self.motor_cmd = tuple(min(max(x, 0.0), 1.0) for x in u)
