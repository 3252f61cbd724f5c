"""The paper's Euler-angle quadrotor model, eq. 1, with the DESIGN §6 corrections.

Inside: the paper's z-up world (ENU axes, as the controllers use) and FLU body; state
[x, y, z, ẋ, ẏ, ż, ρ, χ, η, ρ̇, χ̇, η̇] (``integrate.EULER_LAYOUT``). At the edge: NED/FRD
via the same maps as ``mavlink_defs.frames``.

.. math::

    \\ddot x &= (c_ρ s_χ c_η + s_ρ s_η) T/m − Φ_x (ẋ − w_x)/m + δ_{a,x}/m \\\\
    \\ddot y &= (c_ρ s_χ s_η − s_ρ c_η) T/m − Φ_y (ẏ − w_y)/m + δ_{a,y}/m \\\\
    \\ddot z &= c_ρ c_χ T/m − g − Φ_z (ż − w_z)/m + δ_{a,z}/m \\\\
    \\ddot ρ &= χ̇ η̇ (I_y − I_z)/I_x − χ̇ h_r/I_x − Φ_ρ ρ̇/I_x + (τ_ρ + δ_{b,ρ})/I_x \\\\
    \\ddot χ &= ρ̇ η̇ (I_z − I_x)/I_y + ρ̇ h_r/I_y − Φ_χ χ̇/I_y + (τ_χ + δ_{b,χ})/I_y \\\\
    \\ddot η &= ρ̇ χ̇ (I_x − I_y)/I_z − Φ_η η̇/I_z + (τ_η + δ_{b,η})/I_z

Corrections (DESIGN §6): drag on the translational *velocities* (the print has angular rates),
yaw damping −Φ_η η̇/I_z (the print has −η̇ Φ̇_η), gyroscopic term with h_r = I_r Θ, Θ the
rotor speeds signed by spin direction (1, 3 counter-clockwise positive, z up: Θ = Θ1 − Θ2 + Θ3 − Θ4;
the print's Θ4 + Θ3 − Θ2 − Θ1 does not match its own spin directions). The roll gyroscopic
term keeps the printed sign; the pitch term is +ρ̇ h_r/I_y (the print has −), the sign of
−ω × h_r. Drag is against the air-relative velocity (w = wind, zero in the paper scenario) and
the optional quadratic drag −R (c ⊙ ‖v_a‖ v_b) in body axes is added (zero for the paper vehicle). As in the
paper, Euler rates play the role of body rates in the rotational equations; body rates at the
edge are the exact kinematic ones, ω = W(ρ, χ) [ρ̇, χ̇, η̇].
"""

from __future__ import annotations

import math
from typing import Sequence

from sitl.plant.base import GRAVITY, q_from_euler_f, q_ned_frd_from_enu_flu_f
from sitl.plant.integrate import rk4_step

__all__ = ["EulerModel"]


class EulerModel:
    """Eq. 1 plant (see module docstring).

    Parameters
    ----------
    mass : float [kg]
    inertia : (Ix, Iy, Iz) [kg·m²]
    drag_linear : (Φx, Φy, Φz) [N·s/m]
    drag_rotational : (Φρ, Φχ, Φη) [N·m·s/rad]
    drag_quadratic : (cx, cy, cz) [N·s²/m²], body axes (heading-invariant, ``aero.drag_force``)
    disturbance : object with ``enu_flu(t) -> (δa ENU [N], δb FLU [N·m])`` (6 floats) or None
    ground : bool, a ground plane at z = 0 (z up) with a non-penetration contact
    p_enu, v_enu, euler, euler_rate : initial state (ENU m, m/s; rad; rad/s)
    """

    def __init__(self, *, mass: float, inertia: Sequence[float], drag_linear: Sequence[float],
                 drag_rotational: Sequence[float], drag_quadratic: Sequence[float] = (0.0, 0.0, 0.0),
                 disturbance=None, ground: bool = False,
                 p_enu: Sequence[float] = (0.0, 0.0, 0.0), v_enu: Sequence[float] = (0.0, 0.0, 0.0),
                 euler: Sequence[float] = (0.0, 0.0, 0.0), euler_rate: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.inertia = tuple(float(i) for i in inertia)
        self._Ix, self._Iy, self._Iz = self.inertia
        self._dl = tuple(float(c) for c in drag_linear)
        self._dr = tuple(float(c) for c in drag_rotational)
        self._dq = tuple(float(c) for c in drag_quadratic)
        self._dist = disturbance if (disturbance is not None and getattr(disturbance, "enabled", True)) else None
        self.ground = bool(ground)
        self.set_mass(mass)
        self.x = [float(a) for a in (*p_enu, *v_enu, *euler, *euler_rate)]
        self.on_ground = self.ground and self.x[2] <= 1e-9
        if self.on_ground:
            self.x[2] = 0.0

    def set_mass(self, mass: float) -> None:
        """Change the mass [kg] (payload release)."""
        self.mass = float(mass)
        self._im = 1.0 / self.mass
        self.deriv = self._make_deriv()

    def _make_deriv(self):
        """Build ẋ = f(t, x, u) as a closure over the constants (local-variable speed in CPython)."""
        im = self._im
        Ix, Iy, Iz = self._Ix, self._Iy, self._Iz
        iIx, iIy, iIz = 1.0 / Ix, 1.0 / Iy, 1.0 / Iz
        cyz, czx, cxy = Iy - Iz, Iz - Ix, Ix - Iy
        dlx, dly, dlz = self._dl
        drr, drp, dry = self._dr
        cqx, cqy, cqz = self._dq
        quad = cqx != 0.0 or cqy != 0.0 or cqz != 0.0
        g = GRAVITY
        dist = self._dist.enu_flu if self._dist is not None else None
        cos, sin = math.cos, math.sin

        def deriv(t: float, x: list, u: tuple) -> list:
            """ẋ of eq. 1 (corrected). ``u = (T [N], τρ, τχ, τη [N·m] FLU, h_r [N·m·s] z up, wind ENU (3))``."""
            _, _, _, vx, vy, vz, r, p, y, rd, pd, yd = x
            T, tr, tp, ty, hr, wx, wy, wz = u
            ax, ay, az = vx - wx, vy - wy, vz - wz
            fx, fy, fz = -dlx * ax, -dly * ay, -dlz * az
            cr, sr = cos(r), sin(r)
            cp, sp = cos(p), sin(p)
            cy, sy = cos(y), sin(y)
            if quad:            # aero.drag_force: −R (c ⊙ ‖v_a‖ v_b), v_b = Rᵀ v_a, R = Rz(η) Ry(χ) Rx(ρ)
                r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
                r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
                r20, r21, r22 = -sp, cp * sr, cp * cr
                n = math.sqrt(ax * ax + ay * ay + az * az)
                bx = -cqx * n * (r00 * ax + r10 * ay + r20 * az)
                by = -cqy * n * (r01 * ax + r11 * ay + r21 * az)
                bz = -cqz * n * (r02 * ax + r12 * ay + r22 * az)
                fx += r00 * bx + r01 * by + r02 * bz
                fy += r10 * bx + r11 * by + r12 * bz
                fz += r20 * bx + r21 * by + r22 * bz
            if dist is not None:
                dax, day, daz, dbr, dbp, dby = dist(t)
                fx += dax
                fy += day
                fz += daz
                tr += dbr
                tp += dbp
                ty += dby
            Tm = T * im
            return [vx, vy, vz,
                    (cr * sp * cy + sr * sy) * Tm + fx * im,                  # eq. 1, ẍ
                    (cr * sp * sy - sr * cy) * Tm + fy * im,                  # eq. 1, ÿ
                    cr * cp * Tm - g + fz * im,                               # eq. 1, z̈
                    rd, pd, yd,
                    (pd * yd * cyz - pd * hr - drr * rd + tr) * iIx,          # eq. 1, ρ̈
                    (rd * yd * czx + rd * hr - drp * pd + tp) * iIy,          # eq. 1, χ̈ (gyro sign: −ω×h)
                    (rd * pd * cxy - dry * yd + ty) * iIz]                    # eq. 1, η̈ (−Φη η̇/Iz)

        return deriv

    def step(self, t: float, h: float, thrust: float, tx: float, ty: float, tz: float,
             h_rotor: float, wind_n: float, wind_e: float, wind_d: float) -> None:
        """Advance one step ``h`` with the wrench held; inputs in the wire frames (see ``Plant``).

        FRD torque → FLU (τρ, τχ, τη) = (tx, −ty, −tz); rotor momentum along FRD z → z up: −h;
        wind NED → ENU.
        """
        x0 = self.x
        x = rk4_step(self.deriv, t, x0, h, (thrust, tx, -ty, -tz, -h_rotor, wind_e, wind_n, -wind_d))
        if self.ground and x[2] <= 0.0 and x[5] <= 0.0:
            # Non-penetration contact (inelastic, no bounce): on the pad and pressed onto it, the
            # vehicle holds its horizontal position and attitude; all velocities are zeroed.
            x = [x0[0], x0[1], 0.0, 0.0, 0.0, 0.0, x0[6], x0[7], x0[8], 0.0, 0.0, 0.0]
            self.on_ground = True
        else:
            self.on_ground = False
        self.x = x

    def ned_frd(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(p_ned, v_ned, q FRD→NED (w,x,y,z), ω FRD) as tuples of floats."""
        px, py, pz, vx, vy, vz, r, p, y, rd, pd, yd = self.x
        q = q_ned_frd_from_enu_flu_f(*q_from_euler_f(r, p, y))
        cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        wx = rd - sp * yd                       # body rates FLU from Euler rates (Z-Y-X kinematics)
        wy = cr * pd + sr * cp * yd
        wz = -sr * pd + cr * cp * yd
        return (py, px, -pz), (vy, vx, -vz), q, (wx, -wy, -wz)

    def euler_enu(self) -> tuple[float, float, float]:
        """(ρ, χ, η) [rad], the model's own Euler angles (FLU→ENU)."""
        return (self.x[6], self.x[7], self.x[8])
