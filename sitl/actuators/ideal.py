"""Ideal actuators (paper vehicle): the commanded wrench is applied directly, no lag, no mixer.

The rotor speeds are still needed for the gyroscopic term and telemetry: invert eqs. 2–5
("+" layout, z up) for Θ_i² and clip to the feasible range (DESIGN §6).
"""

from __future__ import annotations

import math

__all__ = ["IdealActuators", "rotor_speeds_from_wrench"]


def rotor_speeds_from_wrench(thrust: float, tx: float, ty: float, tz: float, *, k: float, b: float,
                             arm: float, omega_max: float = math.inf) -> tuple[float, float, float, float]:
    """Invert eqs. 2–5 for rotor speeds [rad/s] from thrust [N] and FRD torque [N·m].

    Eqs. 2–5 are written about z-up FLU axes: τρ = tx, τχ = −ty, τη = −tz. With A = T/k,
    R = τρ/(kl), P = τχ/(kl), Y = τη/b: Θ1² + Θ3² = (A − Y)/2, Θ2² + Θ4² = (A + Y)/2,
    Θ3² − Θ1² = R, Θ4² − Θ2² = P. Each Θi² is clipped to [0, omega_max²].
    """
    A = thrust / k
    R = tx / (k * arm)
    P = -ty / (k * arm)
    Y = -tz / b
    s13 = 0.5 * (A - Y)
    s24 = 0.5 * (A + Y)
    wmax2 = omega_max * omega_max
    s1 = min(max(0.5 * (s13 - R), 0.0), wmax2)
    s2 = min(max(0.5 * (s24 - P), 0.0), wmax2)
    s3 = min(max(0.5 * (s13 + R), 0.0), wmax2)
    s4 = min(max(0.5 * (s24 + P), 0.0), wmax2)
    return (math.sqrt(s1), math.sqrt(s2), math.sqrt(s3), math.sqrt(s4))


class IdealActuators:
    """wrench_norm → SI wrench, applied as commanded.

    Parameters
    ----------
    thrust_max : float [N], torque_max : (3,) [N·m]
        The vehicle's msg-139 normalisation limits (``mavlink_defs.actuator_norm``).
    k, b, arm : the plant's (true) thrust and torque coefficients and arm length, for Θ.
    rotor_inertia : float [kg·m²] I_r.
    omega_max : float [rad/s], clip of the inverted rotor speeds (inf: none).

    Attributes (after ``update``)
    ----------
    thrust, tx, ty, tz : the applied wrench (FRD), h_rotor : rotor momentum along FRD z [N·m·s],
    rotor_omega : (4,) [rad/s], motor_cmd : (4,) thrust fraction of each rotor, 0..1.
    """

    def __init__(self, *, thrust_max: float, torque_max, k: float, b: float, arm: float,
                 rotor_inertia: float, omega_max: float = math.inf) -> None:
        self._tmax = float(thrust_max)
        self._qmax = tuple(float(v) for v in torque_max)
        self._k, self._b, self._l = float(k), float(b), float(arm)
        self._ir = float(rotor_inertia)
        self._wmax = float(omega_max)
        self._f_rotor_max = self._tmax / 4.0
        self.thrust = self.tx = self.ty = self.tz = self.h_rotor = 0.0
        self.rotor_omega = (0.0, 0.0, 0.0, 0.0)
        self.motor_cmd = (0.0, 0.0, 0.0, 0.0)
        self.unallocated = (0.0, 0.0, 0.0, 0.0)
        self.saturated = False
        self._last = None

    def update(self, c0: float, c1: float, c2: float, c3: float, armed: bool) -> None:
        """Apply normalised [roll, pitch, yaw (−1..1), thrust (0..1)], already finite and clipped."""
        key = (c0, c1, c2, c3, armed)
        if key == self._last:
            return
        self._last = key
        if not armed:
            self.thrust = self.tx = self.ty = self.tz = self.h_rotor = 0.0
            self.rotor_omega = self.motor_cmd = (0.0, 0.0, 0.0, 0.0)
            return
        qx, qy, qz = self._qmax
        T, tx, ty, tz = c3 * self._tmax, c0 * qx, c1 * qy, c2 * qz
        self.thrust, self.tx, self.ty, self.tz = T, tx, ty, tz
        w1, w2, w3, w4 = rotor_speeds_from_wrench(T, tx, ty, tz, k=self._k, b=self._b, arm=self._l,
                                                  omega_max=self._wmax)
        self.rotor_omega = (w1, w2, w3, w4)
        # rotor momentum along FRD z: 1, 3 spin counter-clockwise seen from above (angular velocity up = −z_FRD)
        self.h_rotor = self._ir * (-w1 + w2 - w3 + w4)
        k, fm = self._k, self._f_rotor_max
        self.motor_cmd = tuple(min(max(k * w * w / fm, 0.0), 1.0) for w in (w1, w2, w3, w4))
