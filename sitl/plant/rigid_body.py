"""Quaternion 6-DoF rigid body in NED/FRD with gravity, drag, disturbances and ground contact.

.. math::

    \\dot p = v, \\quad m \\dot v = m g e_3 + R(q)(0, 0, −T) + F_{drag}(v − w) + δ_a, \\quad
    \\dot q = ½ q ⊗ (0, ω), \\quad J \\dot ω = τ − ω × Jω − ω × h_r − Φ_{rot} ω + δ_b

State layout: ``integrate.QUAT_LAYOUT``. Drag: linear per world axis, quadratic in body axes,
heading-invariant (``aero.drag_force``, inlined).

Ground contact: a flat pad at p_d = 0 (the initial altitude), a stiff non-penetration
constraint applied after each step, not a spring (no bounce, no sinking): when the vehicle is at
or below the pad and moving down, p_d = 0 and the downward velocity is removed (inelastic). The
landing gear holds the attitude (rates zeroed, q held); Coulomb friction μ acts on the
horizontal velocity with the normal impulse of that step, and when it sticks the horizontal
position is held too, so a resting vehicle does not creep.
"""

from __future__ import annotations

import math
from typing import Sequence

from sitl.plant.base import GRAVITY
from sitl.plant.integrate import rk4_step

__all__ = ["QuadRigidBody"]


class QuadRigidBody:
    """6-DoF body (see module docstring).

    Parameters
    ----------
    mass : float [kg]
    inertia : (Jx, Jy, Jz) [kg·m²], diagonal, FRD
    drag_linear : (3,) [N·s/m], world axes; drag_quadratic : (3,) [N·s²/m²], body FRD axes
    drag_rotational : (3,) [N·m·s/rad], body
    disturbance : object with ``ned_frd(t) -> (δa NED [N], δb FRD [N·m])`` or None
    ground : bool; friction : float μ
    p_ned, v_ned, q, omega_frd : initial state
    """

    def __init__(self, *, mass: float, inertia: Sequence[float], drag_linear: Sequence[float],
                 drag_rotational: Sequence[float], drag_quadratic: Sequence[float] = (0.0, 0.0, 0.0),
                 disturbance=None, ground: bool = True, friction: float = 0.8,
                 p_ned: Sequence[float] = (0.0, 0.0, 0.0), v_ned: Sequence[float] = (0.0, 0.0, 0.0),
                 q: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
                 omega_frd: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.inertia = tuple(float(i) for i in inertia)
        Jx, Jy, Jz = self.inertia
        self._iJ = (1.0 / Jx, 1.0 / Jy, 1.0 / Jz)
        self._cJ = (Jy - Jz, Jz - Jx, Jx - Jy)
        self._dl = tuple(float(c) for c in drag_linear)
        self._dr = tuple(float(c) for c in drag_rotational)
        self._dq = tuple(float(c) for c in drag_quadratic)
        self._dist = disturbance if (disturbance is not None and getattr(disturbance, "enabled", True)) else None
        self.ground = bool(ground)
        self.friction = float(friction)
        self.set_mass(mass)
        qn = math.sqrt(sum(c * c for c in q))
        self.x = [float(a) for a in (*p_ned, *v_ned, *(c / qn for c in q), *omega_frd)]
        self.on_ground = self.ground and self.x[2] >= -1e-9
        if self.on_ground:
            self.x[2] = 0.0

    def set_mass(self, mass: float) -> None:
        """Change the mass [kg] (payload release; a point mass at the centre: J unchanged)."""
        self.mass = float(mass)
        self._im = 1.0 / self.mass
        self.deriv = self._make_deriv()

    def _make_deriv(self):
        """Build ẋ = f(t, x, u) as a closure over the constants (local-variable speed in CPython)."""
        im = self._im
        dln, dle, dld = self._dl
        cqn, cqe, cqd = self._dq
        drp, drq, drr = self._dr
        iJx, iJy, iJz = self._iJ
        cx, cy, cz = self._cJ
        g = GRAVITY
        dist = self._dist.ned_frd if self._dist is not None else None

        def deriv(t: float, x: list, u: tuple) -> list:
            """ẋ. ``u = (T [N], tx, ty, tz [N·m] FRD, h_z [N·m·s] rotor momentum FRD z, wind NED (3))``."""
            _, _, _, vn, ve, vd, qw, qx, qy, qz, p, q, r = x
            T, tx, ty, tz, hz, wn, we, wd = u
            an, ae, ad = vn - wn, ve - we, vd - wd
            # aero.drag_force, inlined: R = R(q) body → world
            r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
            r10, r11, r12 = 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
            r20, r21, r22 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
            s = math.sqrt(an * an + ae * ae + ad * ad)
            bx = -cqn * s * (r00 * an + r10 * ae + r20 * ad)
            by = -cqe * s * (r01 * an + r11 * ae + r21 * ad)
            bz = -cqd * s * (r02 * an + r12 * ae + r22 * ad)
            fn = -dln * an + r00 * bx + r01 * by + r02 * bz
            fe = -dle * ae + r10 * bx + r11 * by + r12 * bz
            fd = -dld * ad + r20 * bx + r21 * by + r22 * bz
            if dist is not None:
                dfn, dfe, dfd, dtx, dty, dtz = dist(t)
                fn += dfn
                fe += dfe
                fd += dfd
                tx += dtx
                ty += dty
                tz += dtz
            # thrust along body −z: world force −T R(q) e3 (third column of R)
            fn -= T * r02
            fe -= T * r12
            fd -= T * r22
            return [vn, ve, vd,
                    fn * im, fe * im, fd * im + g,
                    -0.5 * (qx * p + qy * q + qz * r),
                    0.5 * (qw * p + qy * r - qz * q),
                    0.5 * (qw * q - qx * r + qz * p),
                    0.5 * (qw * r + qx * q - qy * p),
                    (tx + cx * q * r - q * hz - drp * p) * iJx,      # Euler's equation, −ω×h_r gyroscopic
                    (ty + cy * r * p + p * hz - drq * q) * iJy,
                    (tz + cz * p * q - drr * r) * iJz]

        return deriv

    def step(self, t: float, h: float, thrust: float, tx: float, ty: float, tz: float,
             h_rotor: float, wind_n: float, wind_e: float, wind_d: float) -> None:
        """Advance one step ``h`` [s] with the wrench held (see ``sitl.plant.base.Plant``)."""
        x0 = self.x
        x = rk4_step(self.deriv, t, x0, h, (thrust, tx, ty, tz, h_rotor, wind_n, wind_e, wind_d))
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        s = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        x[6], x[7], x[8], x[9] = qw * s, qx * s, qy * s, qz * s
        if self.ground and x[2] >= 0.0:
            x[2] = 0.0
            vd = x[5]
            if vd >= 0.0:
                # pressed onto the pad: inelastic normal impulse m·vd, friction impulse ≤ μ m vd
                vn, ve = x[3], x[4]
                vh = math.sqrt(vn * vn + ve * ve)
                dvf = self.friction * vd
                if vh <= dvf:
                    x[0], x[1], x[3], x[4] = x0[0], x0[1], 0.0, 0.0   # sticks: no creep
                else:
                    s = 1.0 - dvf / vh
                    x[3], x[4] = vn * s, ve * s
                x[5] = 0.0
                x[6], x[7], x[8], x[9] = x0[6], x0[7], x0[8], x0[9]
                x[10] = x[11] = x[12] = 0.0
                self.on_ground = True
            else:
                self.on_ground = False
        else:
            self.on_ground = False
        self.x = x

    def ned_frd(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(p_ned, v_ned, q FRD→NED, ω FRD), tuples of floats."""
        x = self.x
        return (x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12])
