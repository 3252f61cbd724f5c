"""Body-rate PID controller, PX4 ``RateControl`` in plain Python floats.

Frame: body FRD; rates [rad/s], angular acceleration [rad/s²], output torque normalised by the
vehicle's ``limits.torque_max`` (−1..1 per axis), as PX4's ``vehicle_torque_setpoint``. After
PX4 ``src/modules/mc_rate_control/RateControl/RateControl.cpp``: P on the rate error, D on the
measured angular acceleration (no setpoint kick), feed-forward on the setpoint, integrator with
PX4's large-error attenuation, anti-windup from the saturation flags, and a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RateControl", "RateControlStatus"]

_I_ERR_SCALE = 1.0 / math.radians(400.0)  # PX4: integrator fades out for errors ≳ 400 °/s


@dataclass(frozen=True, slots=True)
class RateControlStatus:
    """Inspectable internals (PX4 ``rate_ctrl_status`` as plain data)."""
    integrator: tuple[float, float, float]   # [norm] per axis, FRD
    saturation_positive: tuple[bool, bool, bool]
    saturation_negative: tuple[bool, bool, bool]


class RateControl:
    """PX4 RateControl: ``update(rate, rate_sp, angular_accel, dt, landed) -> torque_norm``.

    Notes
    -----
    PX4's gains P, I, D are multiplied by K in ``mc_rate_control`` (MC_*RATE_K); the caller passes
    the products to ``set_gains``. The integrator is reset (not only frozen) while ``landed``, as
    the brief asks and PX4 does when it resets on the ground before takeoff. Saturation flags come
    from ``set_saturation_status``; the flight controller sets them from its own output clip and,
    if the runner supplies it, the mixer's unallocated torque.
    """

    __slots__ = ("_kp", "_ki", "_kd", "_kff", "_lim_int", "_i", "_sat_pos", "_sat_neg")

    def __init__(self) -> None:
        self._kp = self._ki = self._kd = self._kff = (0.0, 0.0, 0.0)
        self._lim_int = (0.3, 0.3, 0.3)
        self._i = [0.0, 0.0, 0.0]
        self._sat_pos = [False, False, False]
        self._sat_neg = [False, False, False]

    def set_gains(self, p, i, d) -> None:
        """Proportional [norm/(rad/s)], integral [norm/rad], derivative [norm/(rad/s²)] gains (3,) each."""
        self._kp, self._ki, self._kd = tuple(map(float, p)), tuple(map(float, i)), tuple(map(float, d))

    def set_feed_forward_gain(self, ff) -> None:
        """Rate feed-forward gain [norm/(rad/s)] (3,)."""
        self._kff = tuple(map(float, ff))

    def set_integrator_limit(self, lim) -> None:
        """Integrator limit [norm] (3,)."""
        self._lim_int = tuple(map(float, lim))

    def set_saturation_status(self, positive, negative) -> None:
        """Which axes' torque is saturated upward / downward (3 bools each): stops integrating into it."""
        self._sat_pos[:] = positive
        self._sat_neg[:] = negative

    def reset_integral(self) -> None:
        """Zero the integrator."""
        self._i[:] = (0.0, 0.0, 0.0)

    def update(self, rate, rate_sp, angular_accel, dt: float, landed: bool) -> tuple[float, float, float]:
        """Torque setpoint FRD [norm] (unclipped: the caller limits and reports saturation).

        Parameters
        ----------
        rate, rate_sp : 3 floats
            Measured and desired body rates FRD [rad/s].
        angular_accel : 3 floats
            Measured (filtered) angular acceleration FRD [rad/s²] for the D term.
        dt : float
            Time since the last update [s].
        landed : bool
            Resets the integrator while True.
        """
        kp, ki, kd, kff, it = self._kp, self._ki, self._kd, self._kff, self._i
        e0 = rate_sp[0] - rate[0]
        e1 = rate_sp[1] - rate[1]
        e2 = rate_sp[2] - rate[2]
        out = (kp[0] * e0 + it[0] - kd[0] * angular_accel[0] + kff[0] * rate_sp[0],
               kp[1] * e1 + it[1] - kd[1] * angular_accel[1] + kff[1] * rate_sp[1],
               kp[2] * e2 + it[2] - kd[2] * angular_accel[2] + kff[2] * rate_sp[2])
        if landed:
            it[0] = it[1] = it[2] = 0.0
            return out
        sp, sn, lim = self._sat_pos, self._sat_neg, self._lim_int
        for a, e in ((0, e0), (1, e1), (2, e2)):
            # anti-windup: do not integrate further into a saturated direction
            if sp[a] and e > 0.0:
                e = 0.0
            elif sn[a] and e < 0.0:
                e = 0.0
            f = e * _I_ERR_SCALE
            f = 1.0 - f * f     # PX4: attenuate integration on large errors (flips, bumps)
            if f > 0.0:
                ni = it[a] + f * ki[a] * e * dt
                if ni - ni == 0.0:      # finite
                    la = lim[a]
                    it[a] = la if ni > la else (-la if ni < -la else ni)
        return out

    def status(self) -> RateControlStatus:
        """Current integrator and saturation flags."""
        return RateControlStatus(tuple(self._i), tuple(self._sat_pos), tuple(self._sat_neg))  # type: ignore[arg-type]
