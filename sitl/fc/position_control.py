"""Cascaded position → velocity → thrust-vector controller, PX4 ``PositionControl`` in plain floats.

Frame: world NED [m, m/s, m/s²]; thrust is normalised (0..1, hover = MPC_THR_HOVER) and the
attitude setpoint q = (w, x, y, z) FRD→NED. After PX4
``src/modules/mc_pos_control/PositionControl/PositionControl.cpp`` and ``ControlMath.cpp``:
P on position → velocity setpoint (+ feed-forward, limited); PID on velocity (D on the measured
acceleration) → acceleration setpoint; thrust vector with tilt limit, vertical priority with a
horizontal margin and tracking anti-windup; body-z construction → attitude (``bodyz_to_attitude``).
A NaN setpoint component means "not controlled at this level" (PX4 semantics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavlink_defs.constants import STANDARD_GRAVITY

__all__ = ["PositionControl", "PositionControlOutput", "bodyz_to_attitude", "limit_tilt", "constrain_xy"]

_nan = math.nan


def constrain_xy(v0x, v0y, v1x, v1y, vmax):
    """PX4 ``ControlMath::constrainXY``: v0 + s·v1 with |·| ≤ vmax, keeping v0 (the P part) first."""
    sx, sy = v0x + v1x, v0y + v1y
    if math.hypot(sx, sy) <= vmax:
        return sx, sy
    n0 = math.hypot(v0x, v0y)
    if n0 >= vmax:
        return (v0x / n0 * vmax, v0y / n0 * vmax) if n0 > 0.0 else (0.0, 0.0)
    n1 = math.hypot(v1x, v1y)
    if n1 < 1e-9:
        return v0x, v0y
    # largest s in [0, 1] with |v0 + s v1| = vmax (positive root of a quadratic)
    a = n1 * n1
    b = 2.0 * (v0x * v1x + v0y * v1y)
    c = n0 * n0 - vmax * vmax
    s = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    return v0x + s * v1x, v0y + s * v1y


def limit_tilt(bx, by, bz, max_angle):
    """PX4 ``ControlMath::limitTilt`` of unit vector b against world (0, 0, 1) → unit vector."""
    dot = min(max(bz, -1.0), 1.0)
    ang = min(math.acos(dot), max_angle)
    rx, ry = bx, by                     # rejection b − dot·e_z (its z part is 0)
    rn = math.hypot(rx, ry)
    if rn * rn < 1.2e-7:                 # FLT_EPSILON
        rx, ry, rn = 1.0, 0.0, 1.0
    s = math.sin(ang) / rn
    return rx * s, ry * s, math.cos(ang)


def bodyz_to_attitude(bx, by, bz, yaw_sp):
    """PX4 ``ControlMath::bodyzToAttitude``: body z axis (NED, any norm) + yaw [rad] → q (w, x, y, z)."""
    n = math.sqrt(bx * bx + by * by + bz * bz)
    if n * n < 1.2e-7:
        bx, by, bz, n = 0.0, 0.0, 1.0, 1.0
    bx, by, bz = bx / n, by / n, bz / n
    ycx, ycy = -math.sin(yaw_sp), math.cos(yaw_sp)          # y_C, the yaw-only body y axis
    xx, xy, xz = ycy * bz, -ycx * bz, ycx * by - ycy * bx    # x = y_C × z
    if bz < 0.0:
        xx, xy, xz = -xx, -xy, -xz
    if abs(bz) < 1e-6:
        xx, xy, xz = 0.0, 0.0, 1.0
    m = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / m, xy / m, xz / m
    yx, yy, yz = by * xz - bz * xy, bz * xx - bx * xz, bx * xy - by * xx   # y = z × x
    # rotation matrix with columns x, y, z → quaternion (Shepperd)
    r00, r11, r22 = xx, yy, bz
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (yz - by) / s, (bx - xz) / s, (xy - yx) / s)
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = ((yz - by) / s, 0.25 * s, (yx + xy) / s, (bx + xz) / s)
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = ((bx - xz) / s, (yx + xy) / s, 0.25 * s, (by + yz) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = ((xy - yx) / s, (bx + xz) / s, (by + yz) / s, 0.25 * s)
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


@dataclass(frozen=True, slots=True)
class PositionControlOutput:
    """One step's result (world NED, normalised thrust)."""
    q_sp: tuple[float, float, float, float]      # attitude setpoint (w, x, y, z) FRD→NED
    thrust: float                                # collective thrust [0, 1]
    thr_sp_ned: tuple[float, float, float]       # thrust vector [norm], NED (z < 0 lifts)
    vel_sp_ned: tuple[float, float, float]       # velocity setpoint used [m/s]
    acc_sp_ned: tuple[float, float, float]       # acceleration setpoint [m/s²]


class PositionControl:
    """PX4 PositionControl (decoupled horizontal/vertical acceleration, MPC_ACC_DECOUPLE = 1).

    Call the setters (gains, limits, hover thrust), then per step ``update(dt, pos, vel, acc,
    yaw, pos_sp, vel_sp, acc_sp, yaw_sp)``.

    Notes
    -----
    PX4 keeps the vertical velocity integral within ±g; so does this. ``acc`` is the measured
    (filtered) acceleration for the D term; pass zeros if unavailable.
    """

    def __init__(self) -> None:
        self.kp_pos = (0.95, 0.95, 1.0)
        self.kp_vel = (1.8, 1.8, 4.0)
        self.ki_vel = (0.4, 0.4, 2.0)
        self.kd_vel = (0.2, 0.2, 0.0)
        self.lim_vel_xy = 12.0
        self.lim_vel_up = 3.0
        self.lim_vel_down = 1.5
        self.lim_thr_min = 0.12
        self.lim_thr_max = 1.0
        self.lim_thr_xy_margin = 0.3
        self.lim_tilt = math.radians(45.0)
        self.hover_thrust = 0.5
        self._vi = [0.0, 0.0, 0.0]

    def set_gains(self, kp_pos, kp_vel, ki_vel, kd_vel) -> None:
        """Position P [1/s] and velocity P [1/s], I [1/s²], D [-] gains, (x, y, z) each."""
        self.kp_pos, self.kp_vel = tuple(map(float, kp_pos)), tuple(map(float, kp_vel))
        self.ki_vel, self.kd_vel = tuple(map(float, ki_vel)), tuple(map(float, kd_vel))

    def set_velocity_limits(self, horizontal: float, up: float, down: float) -> None:
        """Velocity limits [m/s] (all positive)."""
        self.lim_vel_xy, self.lim_vel_up, self.lim_vel_down = float(horizontal), float(up), float(down)

    def set_thrust_limits(self, thr_min: float, thr_max: float, xy_margin: float) -> None:
        """Collective thrust limits [norm] and the horizontal margin [norm]."""
        self.lim_thr_min, self.lim_thr_max, self.lim_thr_xy_margin = float(thr_min), float(thr_max), float(xy_margin)

    def set_tilt_limit(self, tilt: float) -> None:
        """Maximum tilt [rad]."""
        self.lim_tilt = float(tilt)

    def set_hover_thrust(self, hover: float) -> None:
        """Hover thrust [norm] (MPC_THR_HOVER)."""
        self.hover_thrust = float(hover)

    def reset_integral(self) -> None:
        """Zero the velocity integrator."""
        self._vi[:] = (0.0, 0.0, 0.0)

    @property
    def integral(self) -> tuple[float, float, float]:
        """Velocity integrator [m/s²], NED."""
        return self._vi[0], self._vi[1], self._vi[2]

    def update(self, dt, pos, vel, acc, pos_sp, vel_sp=(_nan, _nan, _nan),
               acc_sp=(_nan, _nan, _nan), yaw_sp: float = 0.0) -> PositionControlOutput:
        """One control step.

        Parameters
        ----------
        dt : float
            Step [s].
        pos, vel, acc : 3 floats
            Measured position [m], velocity [m/s], acceleration [m/s²] (NED).
        pos_sp, vel_sp, acc_sp : 3 floats
            Setpoints (NED); NaN components are not controlled / no feed-forward.
        yaw_sp : float
            Yaw setpoint [rad] (heading, NED).
        """
        vs = self._velocity_setpoint(pos, pos_sp, vel_sp)
        ve, ac = self._acceleration_setpoint(vs, vel, acc, acc_sp)
        tx, ty, tz = self._thrust_vector(ac, ve)
        self._integrate(dt, ac, tx, ty, ve)
        # --- thrust vector → attitude (PX4 thrustToAttitude)
        q_sp = bodyz_to_attitude(-tx, -ty, -tz, yaw_sp)
        thrust = math.sqrt(tx * tx + ty * ty + tz * tz)
        return PositionControlOutput(q_sp, thrust, (tx, ty, tz), (vs[0], vs[1], vs[2]), (ac[0], ac[1], ac[2]))

    def _velocity_setpoint(self, pos, pos_sp, vel_sp) -> list:
        """Position P → velocity setpoint [m/s] NED, limited (PX4 _positionControl); NaN = uncontrolled."""
        kp = self.kp_pos
        vp = [0.0, 0.0, 0.0]
        vs = [0.0, 0.0, 0.0]
        for a in range(3):
            p = (pos_sp[a] - pos[a]) * kp[a] if not math.isnan(pos_sp[a]) else _nan
            f = vel_sp[a]
            if math.isnan(p):
                vs[a] = f                      # velocity only (NaN if neither: uncontrolled)
                vp[a] = 0.0
            else:
                vs[a] = p + (f if not math.isnan(f) else 0.0)
                vp[a] = p
        if not (math.isnan(vs[0]) or math.isnan(vs[1])):
            vs[0], vs[1] = constrain_xy(vp[0], vp[1], vs[0] - vp[0], vs[1] - vp[1], self.lim_vel_xy)
        if not math.isnan(vs[2]):
            vs[2] = min(max(vs[2], -self.lim_vel_up), self.lim_vel_down)
        return vs

    def _acceleration_setpoint(self, vs, vel, acc, acc_sp) -> tuple[list, list]:
        """Velocity PID → (velocity error [m/s], acceleration setpoint [m/s²]) NED (PX4 _velocityControl)."""
        kv, kd = self.kp_vel, self.kd_vel
        vi = self._vi
        vi[2] = min(max(vi[2], -STANDARD_GRAVITY), STANDARD_GRAVITY)
        ve = [0.0, 0.0, 0.0]
        ac = [0.0, 0.0, 0.0]
        for a in range(3):
            e = vs[a] - vel[a]
            if math.isnan(e):
                e = 0.0
                av = 0.0
            else:
                av = e * kv[a] + vi[a] - acc[a] * kd[a]
            ve[a] = e
            ff = acc_sp[a]
            ac[a] = av + (ff if not math.isnan(ff) else 0.0)
        return ve, ac

    def _thrust_vector(self, ac, ve) -> tuple[float, float, float]:
        """Acceleration → thrust vector (normalised, NED) with vertical priority (PX4 _accelerationControl,
        decoupled); zeroes the vertical velocity error in ``ve`` at a thrust limit (anti-windup)."""
        hov = self.hover_thrust
        n = math.sqrt(ac[0] * ac[0] + ac[1] * ac[1] + STANDARD_GRAVITY * STANDARD_GRAVITY)
        bx, by, bz = limit_tilt(-ac[0] / n, -ac[1] / n, STANDARD_GRAVITY / n, self.lim_tilt)
        thr_z_ned = ac[2] * (hov / STANDARD_GRAVITY) - hov
        coll = min(thr_z_ned / bz, -self.lim_thr_min)
        tx, ty, tz = bx * coll, by * coll, bz * coll
        # vertical anti-windup
        if (tz >= -self.lim_thr_min and ve[2] >= 0.0) or (tz <= -self.lim_thr_max and ve[2] <= 0.0):
            ve[2] = 0.0
        # vertical priority with a horizontal margin
        txy = math.hypot(tx, ty)
        tmax2 = self.lim_thr_max * self.lim_thr_max
        alloc_h = min(txy, self.lim_thr_xy_margin)
        tz = max(tz, -math.sqrt(max(tmax2 - alloc_h * alloc_h, 0.0)))
        txy_max2 = tmax2 - tz * tz
        txy_max = math.sqrt(txy_max2) if txy_max2 > 0.0 else 0.0
        if txy > txy_max:
            tx, ty = tx / txy * txy_max, ty / txy * txy_max
        return tx, ty, tz

    def _integrate(self, dt, ac, tx, ty, ve) -> None:
        """Velocity integrator step [m/s²] with PX4's horizontal tracking anti-windup (Rundqwist 1990)."""
        kv, ki, vi = self.kp_vel, self.ki_vel, self._vi
        k_acc = STANDARD_GRAVITY / self.hover_thrust
        apx, apy = tx * k_acc, ty * k_acc
        if ac[0] * ac[0] + ac[1] * ac[1] > apx * apx + apy * apy:
            lx, ly = apx, apy
        else:
            lx, ly = ac[0], ac[1]
        arw = 2.0 / kv[0] if kv[0] > 0.0 else 0.0
        ve[0] -= arw * (ac[0] - lx)
        ve[1] -= arw * (ac[1] - ly)
        for a in range(3):
            ni = vi[a] + ve[a] * ki[a] * dt
            if math.isfinite(ni):
                vi[a] = ni
