"""Mixer for the "+" layout of eqs. 2–5 with PX4-style sequential desaturation.

Rotor positions in body FRD (arm length l), derived from eqs. 2–5 (written about z-up FLU axes):

=====  ==============  ==============================  =================
rotor  position (FRD)  spin (seen from above)           reaction torque
=====  ==============  ==============================  =================
1      (0, +l, 0)      counter-clockwise                clockwise (+z FRD)
2      (+l, 0, 0)      clockwise                        counter-clockwise
3      (0, −l, 0)      counter-clockwise                clockwise
4      (−l, 0, 0)      clockwise                        counter-clockwise
=====  ==============  ==============================  =================

so that, with rotor thrusts f_i = k Θ_i² (FRD torques: τx = τρ, τy = −τχ, τz = −τη):
τx = l (f3 − f1) (positive: rolls right side down), τy = l (f2 − f4) (positive: nose up),
τz = (b/k)(f1 + f3 − f2 − f4) (positive: yaws clockwise seen from above), T = Σ f_i.

Motor commands u_i ∈ [0, 1] are thrust fractions between armed idle and full speed at full
battery: f_i = f_idle + (f_max − f_idle) u_i, f_idle = k ω_idle², f_max = k ω_max² (the ESC then
linearises with THR_MDL_FAC). The mixer uses the *nominal* vehicle (it is the FC's).

Desaturation follows PX4's ``ControlAllocationSequentialDesaturation::mixAirmodeDisabled``
(MC_AIRMODE = 0): roll, pitch and thrust are mixed first; thrust may only be reduced to
unsaturate; then roll and pitch are reduced if still needed; yaw is added last and reduced first
(with PX4's 15 % headroom above full), and thrust is reduced once more. Roll/pitch authority
therefore survives saturation, yaw gives way first, and collective is shifted before roll/pitch
are cut. What could not be allocated is reported in the normalised wrench units.
"""

from __future__ import annotations

__all__ = ["Mixer"]

_EPS = 1e-7
_YAW_MARGIN = 0.15   # PX4 MINIMUM_YAW_MARGIN


def _gain_max(vec: tuple, u: list, umax: float) -> float:
    """PX4 ``computeDesaturationGain`` for bounds [0, umax]: the shift along ``vec`` that best unsaturates ``u``."""
    k_min = 0.0
    k_max = 0.0
    for v, x in zip(vec, u):
        if -_EPS < v < _EPS:
            continue
        if x < 0.0:
            k = -x / v
            k_min = min(k_min, k)
            k_max = max(k_max, k)
        if x > umax:
            k = (umax - x) / v
            k_min = min(k_min, k)
            k_max = max(k_max, k)
    return k_min + k_max


def _desaturate(u: list, vec: tuple, umax: float = 1.0, reduce_only: bool = False) -> None:
    """PX4 ``desaturateActuators`` (in place): full gain, then half of the remaining one."""
    g = _gain_max(vec, u, umax)
    if reduce_only and g > 0.0:
        return
    for i in range(4):
        u[i] += g * vec[i]
    g = 0.5 * _gain_max(vec, u, umax)
    if reduce_only and g > 0.0:
        return
    for i in range(4):
        u[i] += g * vec[i]


class Mixer:
    """Normalised wrench → motor thrust fractions u (4,), with desaturation.

    Parameters
    ----------
    k, b : nominal thrust [N·s²] and torque [N·m·s²] coefficients; arm : l [m]
    omega_idle, omega_max : [rad/s] armed idle and full speed at full battery
    thrust_max : float [N], torque_max : (3,) [N·m], the msg-139 normalisation limits

    Attributes (after ``mix``)
    ----------
    u : tuple of 4 float, motor commands 0..1
    unallocated : (4,) normalised [roll, pitch, yaw, thrust] demanded − achieved
    saturated : bool, something could not be allocated
    """

    def __init__(self, *, k: float, b: float, arm: float, omega_idle: float, omega_max: float,
                 thrust_max: float, torque_max) -> None:
        self.f_idle = k * omega_idle * omega_idle
        self.df = k * (omega_max * omega_max - omega_idle * omega_idle)
        self._l = arm
        self._bk = b / k
        self._tmax = float(thrust_max)
        self._qmax = tuple(float(x) for x in torque_max)
        df = self.df
        # motor-command change per unit of normalised control (columns of the mix matrix)
        r = self._qmax[0] / (2.0 * arm * df)
        p = self._qmax[1] / (2.0 * arm * df)
        y = self._qmax[2] / (4.0 * self._bk * df)
        t = self._tmax / (4.0 * df)
        self.col_roll = (-r, 0.0, r, 0.0)
        self.col_pitch = (0.0, p, 0.0, -p)
        self.col_yaw = (y, -y, y, -y)
        self.col_thrust = (t, t, t, t)
        self._u_offset = -self.f_idle / df          # u of zero thrust
        self.u = (0.0, 0.0, 0.0, 0.0)
        self.unallocated = (0.0, 0.0, 0.0, 0.0)
        self.saturated = False

    def wrench_from_u(self, u) -> tuple[float, float, float, float]:
        """Normalised [roll, pitch, yaw, thrust] the nominal vehicle makes with commands ``u``."""
        u1, u2, u3, u4 = u
        df, l = self.df, self._l
        qx, qy, qz = self._qmax
        return (l * df * (u3 - u1) / qx, l * df * (u2 - u4) / qy,
                self._bk * df * (u1 + u3 - u2 - u4) / qz,
                (4.0 * self.f_idle + df * (u1 + u2 + u3 + u4)) / self._tmax)

    def mix(self, roll: float, pitch: float, yaw: float, thrust: float) -> tuple[float, float, float, float]:
        """Allocate normalised [roll, pitch, yaw (−1..1), thrust (0..1)] → u (4,) ∈ [0, 1]."""
        cr, cp, cy, ct = self.col_roll, self.col_pitch, self.col_yaw, self.col_thrust
        u0 = self._u_offset + ct[0] * thrust
        r, p, y = cr[2] * roll, cp[1] * pitch, cy[0] * yaw
        u1, u2, u3, u4 = u0 - r + y, u0 + p - y, u0 + r + y, u0 - p - y
        if (0.0 <= u1 <= 1.0 and 0.0 <= u2 <= 1.0 and 0.0 <= u3 <= 1.0 and 0.0 <= u4 <= 1.0
                and 0.0 <= u0 - r <= 1.0 and 0.0 <= u0 + r <= 1.0 and 0.0 <= u0 + p <= 1.0 and 0.0 <= u0 - p <= 1.0):
            # nothing saturates, with or without yaw: every desaturation gain below would be zero
            self.u = uc = (u1, u2, u3, u4)
            self.unallocated = (0.0, 0.0, 0.0, 0.0)
            self.saturated = False
            return uc
        u = [u0 - r, u0 + p, u0 + r, u0 - p]
        _desaturate(u, ct, reduce_only=True)        # only reduce thrust
        _desaturate(u, cr)                          # then roll/pitch if needed
        _desaturate(u, cp)
        for i in range(4):                          # yaw last (PX4 mixYaw)
            u[i] += cy[i] * yaw
        _desaturate(u, cy, umax=1.0 + _YAW_MARGIN)
        _desaturate(u, ct, reduce_only=True)
        uc = tuple(0.0 if x < 0.0 else (1.0 if x > 1.0 else x) for x in u)
        self.u = uc
        a = self.wrench_from_u(uc)
        un = (roll - a[0], pitch - a[1], yaw - a[2], thrust - a[3])
        self.unallocated = un
        self.saturated = any(abs(x) > 1e-6 for x in un)
        return uc
