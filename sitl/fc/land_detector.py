"""Multicopter land detector, after PX4 ``MulticopterLandDetector`` (three hysteresis stages).

Inputs per step: the estimator's ground-contact flag (truth-based contact in this SITL, what a
range finder plus vertical-velocity logic gives PX4), NED velocity [m/s], and the collective thrust
setpoint [0, 1]. Stages: ground contact (contact, |v_z| < LNDMC_Z_VEL_MAX, |v_xy| < LNDMC_XY_VEL_MAX)
→ maybe landed (plus low thrust: below MPC_THR_MIN + LNDMC_LOW_T_THR·(MPC_THR_HOVER − MPC_THR_MIN))
→ landed; each stage must hold for LNDMC_TRIG_TIME / 3. Leaving contact ends "landed" at once
(PX4 lets take-off through without delay too).
"""

from __future__ import annotations

import math

__all__ = ["LandDetector"]


class LandDetector:
    """Three-stage land detector; ``update(t, on_ground, vel_ned, thrust_sp) -> landed``.

    Parameters
    ----------
    landed : bool
        Initial state (True on the pad, False for an airborne start).
    """

    __slots__ = ("trig_time", "z_vel_max", "xy_vel_max", "low_thrust", "landed", "maybe_landed",
                 "ground_contact", "_t_contact", "_t_maybe", "_t_landed")

    def __init__(self, landed: bool = True) -> None:
        self.trig_time = 1.0
        self.z_vel_max = 0.5
        self.xy_vel_max = 1.5
        self.low_thrust = 0.2
        self.landed = bool(landed)
        self.maybe_landed = bool(landed)
        self.ground_contact = bool(landed)
        self._t_contact = self._t_maybe = self._t_landed = math.inf

    def configure(self, trig_time: float, z_vel_max: float, xy_vel_max: float, low_thrust: float) -> None:
        """LNDMC_TRIG_TIME [s], LNDMC_Z_VEL_MAX, LNDMC_XY_VEL_MAX [m/s], low-thrust level [norm]."""
        self.trig_time, self.z_vel_max = float(trig_time), float(z_vel_max)
        self.xy_vel_max, self.low_thrust = float(xy_vel_max), float(low_thrust)

    def force(self, landed: bool) -> None:
        """Set all stages (used at arming on the pad / disarm)."""
        self.landed = self.maybe_landed = self.ground_contact = bool(landed)
        self._t_contact = self._t_maybe = self._t_landed = math.inf

    def update(self, t: float, on_ground: bool, vn: float, ve: float, vd: float, thrust_sp: float) -> bool:
        """Advance the stages at time ``t`` [s]; returns ``landed``."""
        stage = self.trig_time / 3.0
        contact_raw = bool(on_ground) and abs(vd) < self.z_vel_max and math.hypot(vn, ve) < self.xy_vel_max
        if not on_ground:
            self.force(False)
            return False
        # ground contact
        if contact_raw:
            if self._t_contact == math.inf:
                self._t_contact = t
            if t - self._t_contact >= stage:
                self.ground_contact = True
        else:
            self._t_contact = math.inf
            self.ground_contact = False
        # maybe landed
        if self.ground_contact and thrust_sp <= self.low_thrust:
            if self._t_maybe == math.inf:
                self._t_maybe = t
            if t - self._t_maybe >= stage:
                self.maybe_landed = True
        else:
            self._t_maybe = math.inf
            if not self.landed:
                self.maybe_landed = False
        # landed
        if self.maybe_landed:
            if self._t_landed == math.inf:
                self._t_landed = t
            if t - self._t_landed >= stage:
                self.landed = True
        else:
            self._t_landed = math.inf
        return self.landed
