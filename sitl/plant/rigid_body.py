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

import numpy as np

from mavlink_defs.jit import njit
from sitl.environment.disturbances import paper_disturbance_enu_flu
from mavlink_defs.constants import STANDARD_GRAVITY
from sitl.plant.base import PackedState
from sitl.plant.integrate import rk4_combine, rk4_stage

__all__ = ["QuadRigidBody", "quat_deriv", "quat_rk4", "quat_step", "quat_advance"]

# constants vector ``c`` of the kernels (``QuadRigidBody._params``):
# 1/m, linear drag NED (3), quadratic drag FRD (3), rotational drag (3), 1/J (3), J cross terms
# (Jy − Jz, Jz − Jx, Jx − Jy), g, then the disturbance's ``PaperDisturbance.params`` (6; zeros: none)
_C_DIST = 17


@njit
def quat_deriv(t: float, x: np.ndarray, u: np.ndarray, c: np.ndarray) -> np.ndarray:
    """ẋ (13,) of the module's equations at ``t`` [s].

    ``x`` (13,) ``integrate.QUAT_LAYOUT``; ``u`` = (T [N], tx, ty, tz [N·m] FRD, h_z [N·m·s]
    rotor momentum FRD z, wind NED (3) [m/s]); ``c`` the constants (see ``_C_DIST``).
    """
    vn, ve, vd, qw, qx, qy, qz, p, q, r = x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12]
    T, tx, ty, tz, hz = u[0], u[1], u[2], u[3], u[4]
    an, ae, ad = vn - u[5], ve - u[6], vd - u[7]
    # aero.drag_force, inlined: R = R(q) body → world
    r00, r01 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz)
    r02, r10 = 2.0 * (qx * qz + qw * qy), 2.0 * (qx * qy + qw * qz)
    r11, r12 = 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
    r20, r21 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    s = math.sqrt(an * an + ae * ae + ad * ad)
    bx = -c[4] * s * (r00 * an + r10 * ae + r20 * ad)
    by = -c[5] * s * (r01 * an + r11 * ae + r21 * ad)
    bz = -c[6] * s * (r02 * an + r12 * ae + r22 * ad)
    fn = -c[1] * an + r00 * bx + r01 * by + r02 * bz
    fe = -c[2] * ae + r10 * bx + r11 * by + r12 * bz
    fd = -c[3] * ad + r20 * bx + r21 * by + r22 * bz
    if c[_C_DIST] != 0.0:     # δa ENU, δb FLU → NED, FRD (``PaperDisturbance.ned_frd``)
        dax, day, daz, dbx, dby, dbz = paper_disturbance_enu_flu(t, c[_C_DIST:])
        fn += day
        fe += dax
        fd += -daz
        tx += dbx
        ty += -dby
        tz += -dbz
    # thrust along body −z: world force −T R(q) e3 (third column of R)
    fn -= T * r02
    fe -= T * r12
    fd -= T * r22
    im = c[0]
    out = np.empty(13)
    out[0], out[1], out[2] = vn, ve, vd
    out[3], out[4], out[5] = fn * im, fe * im, fd * im + c[16]
    out[6] = -0.5 * (qx * p + qy * q + qz * r)
    out[7] = 0.5 * (qw * p + qy * r - qz * q)
    out[8] = 0.5 * (qw * q - qx * r + qz * p)
    out[9] = 0.5 * (qw * r + qx * q - qy * p)
    out[10] = (tx + c[13] * q * r - q * hz - c[7] * p) * c[10]     # Euler's equation, −ω×h_r gyroscopic
    out[11] = (ty + c[14] * r * p + p * hz - c[8] * q) * c[11]
    out[12] = (tz + c[15] * p * q - c[9] * r) * c[12]
    return out


@njit
def quat_rk4(t: float, x: np.ndarray, h: float, u: np.ndarray, c: np.ndarray) -> np.ndarray:
    """One classical RK4 step ``h`` [s] of ``quat_deriv`` with ``u`` held (``integrate.rk4_step``)."""
    h2 = 0.5 * h
    k1 = quat_deriv(t, x, u, c)
    k2 = quat_deriv(t + h2, rk4_stage(x, h2, k1), u, c)
    k3 = quat_deriv(t + h2, rk4_stage(x, h2, k2), u, c)
    k4 = quat_deriv(t + h, rk4_stage(x, h, k3), u, c)
    return rk4_combine(x, h, k1, k2, k3, k4)


@njit
def quat_step(t: float, h: float, x0: np.ndarray, u: np.ndarray, c: np.ndarray, ground: bool,
              friction: float) -> tuple:
    """RK4 step, quaternion renormalisation, then the ground contact (module doc).

    Returns (x (13,) new array, on_ground).
    """
    x = quat_rk4(t, x0, h, u, c)
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    s = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    x[6], x[7], x[8], x[9] = qw * s, qx * s, qy * s, qz * s
    if not (ground and x[2] >= 0.0):
        return x, False
    x[2] = 0.0
    vd = x[5]
    if vd < 0.0:
        return x, False
    # pressed onto the pad: inelastic normal impulse m·vd, friction impulse ≤ μ m vd
    vn, ve = x[3], x[4]
    vh = math.sqrt(vn * vn + ve * ve)
    dvf = friction * vd
    if vh <= dvf:
        x[0], x[1], x[3], x[4] = x0[0], x0[1], 0.0, 0.0   # sticks: no creep
    else:
        s = 1.0 - dvf / vh
        x[3], x[4] = vn * s, ve * s
    x[5] = 0.0
    x[6], x[7], x[8], x[9] = x0[6], x0[7], x0[8], x0[9]
    x[10] = x[11] = x[12] = 0.0
    return x, True


@njit
def quat_advance(t: float, h: float, x: np.ndarray, u: np.ndarray, c: np.ndarray, gf: np.ndarray,
                 flags: np.ndarray, thrust: float, tx: float, ty: float, tz: float, h_rotor: float,
                 wind_n: float, wind_e: float, wind_d: float) -> None:
    """``quat_step`` in place: ``x`` (13,) advanced, ``flags[0]`` = on_ground; inputs in the wire
    frames (``QuadRigidBody.step``); ``u`` (8,) scratch; ``gf`` = (ground 0/1, friction μ)."""
    u[0], u[1], u[2], u[3], u[4], u[5], u[6], u[7] = thrust, tx, ty, tz, h_rotor, wind_n, wind_e, wind_d
    xn, og = quat_step(t, h, x, u, c, gf[0] != 0.0, gf[1])
    x[:] = xn
    flags[0] = 1.0 if og else 0.0


class QuadRigidBody(PackedState):
    """6-DoF body (see module docstring); state ``x`` (13,) float64, updated in place every step.

    Parameters
    ----------
    mass : float [kg]
    inertia : (Jx, Jy, Jz) [kg·m²], diagonal, FRD
    drag_linear : (3,) [N·s/m], world axes; drag_quadratic : (3,) [N·s²/m²], body FRD axes
    drag_rotational : (3,) [N·m·s/rad], body
    disturbance : ``PaperDisturbance`` (its ``params``) or None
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
        self._dl = tuple(float(c) for c in drag_linear)
        self._dr = tuple(float(c) for c in drag_rotational)
        self._dq = tuple(float(c) for c in drag_quadratic)
        self._dist = disturbance if (disturbance is not None and getattr(disturbance, "enabled", True)) else None
        self.ground = bool(ground)
        self.friction = float(friction)
        self._gf = np.array([1.0 if self.ground else 0.0, self.friction])
        self.set_mass(mass)
        qn = math.sqrt(sum(c * c for c in q))
        self.x = np.array([float(a) for a in (*p_ned, *v_ned, *(c / qn for c in q), *omega_frd)])
        self.flags = np.zeros(1)                   # (on_ground,)
        self.on_ground = bool(self.ground and self.x[2] >= -1e-9)
        if self.on_ground:
            self.x[2] = 0.0
        self._u = np.zeros(8)

    def set_mass(self, mass: float) -> None:
        """Change the mass [kg] (payload release; a point mass at the centre: J unchanged)."""
        self.mass = float(mass)
        Jx, Jy, Jz = self.inertia
        dist = self._dist.params if self._dist is not None else np.zeros(6)
        c = np.array([1.0 / self.mass, *self._dl, *self._dq, *self._dr, 1.0 / Jx, 1.0 / Jy,
                      1.0 / Jz, Jy - Jz, Jz - Jx, Jx - Jy, STANDARD_GRAVITY, *dist])
        self._set_params(c)

    def deriv(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """ẋ as a list (``quat_deriv``); ``u`` = (T, tx, ty, tz, h_z, wind NED (3))."""
        return quat_deriv(t, np.asarray(x, dtype=float), np.asarray(u, dtype=float), self._params).tolist()

    def step(self, t: float, h: float, thrust: float, tx: float, ty: float, tz: float,
             h_rotor: float, wind_n: float, wind_e: float, wind_d: float) -> None:
        """Advance one step ``h`` [s] with the wrench held (see ``sitl.plant.base.Plant``)."""
        quat_advance(t, h, self.x, self._u, self._params, self._gf, self.flags, thrust, tx, ty, tz, h_rotor,
                     wind_n, wind_e, wind_d)

    def ned_frd(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(p_ned, v_ned, q FRD→NED, ω FRD), tuples of floats."""
        x = self.x.tolist()
        return (x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12])
