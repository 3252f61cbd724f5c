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

import numpy as np

from mavlink_defs.jit import njit
from sitl.environment.disturbances import paper_disturbance_enu_flu
from mavlink_defs.constants import STANDARD_GRAVITY
from sitl.plant.base import PackedState, q_from_euler_f, q_ned_frd_from_enu_flu_f
from sitl.plant.integrate import rk4_combine, rk4_stage

__all__ = ["EulerModel", "euler_deriv", "euler_rk4", "euler_step", "euler_advance"]

# constants vector ``c`` of the kernels (``EulerModel._params``): 1/m, 1/I (3), I cross terms
# (Iy − Iz, Iz − Ix, Ix − Iy), linear drag (3), rotational drag (3), quadratic drag (3), quadratic
# drag on (0/1), g, then ``PaperDisturbance.params`` (6; zeros: none)
_C_DIST = 18


@njit
def euler_deriv(t: float, x: np.ndarray, u: np.ndarray, c: np.ndarray) -> np.ndarray:
    """ẋ (12,) of eq. 1 (corrected, module doc) at ``t`` [s].

    ``x`` (12,) ``integrate.EULER_LAYOUT``; ``u`` = (T [N], τρ, τχ, τη [N·m] FLU, h_r [N·m·s]
    z up, wind ENU (3) [m/s]); ``c`` the constants (see ``_C_DIST``).
    """
    vx, vy, vz, r, p, y, rd, pd, yd = x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11]
    T, tr, tp, ty, hr = u[0], u[1], u[2], u[3], u[4]
    ax, ay, az = vx - u[5], vy - u[6], vz - u[7]
    fx, fy, fz = -c[7] * ax, -c[8] * ay, -c[9] * az
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    if c[16] != 0.0:    # aero.drag_force: −R (c ⊙ ‖v_a‖ v_b), v_b = Rᵀ v_a, R = Rz(η) Ry(χ) Rx(ρ)
        r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        r20, r21, r22 = -sp, cp * sr, cp * cr
        n = math.sqrt(ax * ax + ay * ay + az * az)
        bx = -c[13] * n * (r00 * ax + r10 * ay + r20 * az)
        by = -c[14] * n * (r01 * ax + r11 * ay + r21 * az)
        bz = -c[15] * n * (r02 * ax + r12 * ay + r22 * az)
        fx += r00 * bx + r01 * by + r02 * bz
        fy += r10 * bx + r11 * by + r12 * bz
        fz += r20 * bx + r21 * by + r22 * bz
    if c[_C_DIST] != 0.0:
        dax, day, daz, dbr, dbp, dby = paper_disturbance_enu_flu(t, c[_C_DIST:])
        fx += dax
        fy += day
        fz += daz
        tr += dbr
        tp += dbp
        ty += dby
    im = c[0]
    Tm = T * im
    out = np.empty(12)
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = (cr * sp * cy + sr * sy) * Tm + fx * im                  # eq. 1, ẍ
    out[4] = (cr * sp * sy - sr * cy) * Tm + fy * im                  # eq. 1, ÿ
    out[5] = cr * cp * Tm - c[17] + fz * im                           # eq. 1, z̈
    out[6], out[7], out[8] = rd, pd, yd
    out[9] = (pd * yd * c[4] - pd * hr - c[10] * rd + tr) * c[1]      # eq. 1, ρ̈
    out[10] = (rd * yd * c[5] + rd * hr - c[11] * pd + tp) * c[2]     # eq. 1, χ̈ (gyro sign: −ω×h)
    out[11] = (rd * pd * c[6] - c[12] * yd + ty) * c[3]               # eq. 1, η̈ (−Φη η̇/Iz)
    return out


@njit
def euler_rk4(t: float, x: np.ndarray, h: float, u: np.ndarray, c: np.ndarray) -> np.ndarray:
    """One classical RK4 step ``h`` [s] of ``euler_deriv`` with ``u`` held (``integrate.rk4_step``)."""
    h2 = 0.5 * h
    k1 = euler_deriv(t, x, u, c)
    k2 = euler_deriv(t + h2, rk4_stage(x, h2, k1), u, c)
    k3 = euler_deriv(t + h2, rk4_stage(x, h2, k2), u, c)
    k4 = euler_deriv(t + h, rk4_stage(x, h, k3), u, c)
    return rk4_combine(x, h, k1, k2, k3, k4)


@njit
def euler_step(t: float, h: float, x0: np.ndarray, u: np.ndarray, c: np.ndarray, ground: bool) -> tuple:
    """RK4 step, then the non-penetration contact (z up); returns (x (12,) new array, on_ground)."""
    x = euler_rk4(t, x0, h, u, c)
    if ground and x[2] <= 0.0 and x[5] <= 0.0:
        # Non-penetration contact (inelastic, no bounce): on the pad and pressed onto it, the
        # vehicle holds its horizontal position and attitude; all velocities are zeroed.
        x[:] = 0.0
        x[0], x[1], x[6], x[7], x[8] = x0[0], x0[1], x0[6], x0[7], x0[8]
        return x, True
    return x, False


@njit
def euler_advance(t: float, h: float, x: np.ndarray, u: np.ndarray, c: np.ndarray, gf: np.ndarray,
                  flags: np.ndarray, thrust: float, tx: float, ty: float, tz: float, h_rotor: float,
                  wind_n: float, wind_e: float, wind_d: float) -> None:
    """``euler_step`` in place: ``x`` (12,) advanced, ``flags[0]`` = on_ground; inputs in the wire
    frames (``EulerModel.step``); ``u`` (8,) scratch; ``gf`` = (ground 0/1,).

    FRD torque → FLU (τρ, τχ, τη) = (tx, −ty, −tz); rotor momentum along FRD z → z up: −h;
    wind NED → ENU.
    """
    u[0], u[1], u[2], u[3], u[4], u[5], u[6], u[7] = thrust, tx, -ty, -tz, -h_rotor, wind_e, wind_n, -wind_d
    xn, og = euler_step(t, h, x, u, c, gf[0] != 0.0)
    x[:] = xn
    flags[0] = 1.0 if og else 0.0


class EulerModel(PackedState):
    """Eq. 1 plant (see module docstring); state ``x`` (12,) float64, updated in place every step.

    Parameters
    ----------
    mass : float [kg]
    inertia : (Ix, Iy, Iz) [kg·m²]
    drag_linear : (Φx, Φy, Φz) [N·s/m]
    drag_rotational : (Φρ, Φχ, Φη) [N·m·s/rad]
    drag_quadratic : (cx, cy, cz) [N·s²/m²], body axes (heading-invariant, ``aero.drag_force``)
    disturbance : ``PaperDisturbance`` (its ``params``) or None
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
        self._gf = np.array([1.0 if self.ground else 0.0])
        self.set_mass(mass)
        self.x = np.array([float(a) for a in (*p_enu, *v_enu, *euler, *euler_rate)])
        self.flags = np.zeros(1)                   # (on_ground,)
        self.on_ground = bool(self.ground and self.x[2] <= 1e-9)
        if self.on_ground:
            self.x[2] = 0.0
        self._u = np.zeros(8)

    def set_mass(self, mass: float) -> None:
        """Change the mass [kg] (payload release)."""
        self.mass = float(mass)
        Ix, Iy, Iz = self.inertia
        quad = 1.0 if any(c != 0.0 for c in self._dq) else 0.0
        dist = self._dist.params if self._dist is not None else np.zeros(6)
        c = np.array([1.0 / self.mass, 1.0 / Ix, 1.0 / Iy, 1.0 / Iz, Iy - Iz, Iz - Ix, Ix - Iy,
                      *self._dl, *self._dr, *self._dq, quad, STANDARD_GRAVITY, *dist])
        self._set_params(c)

    def deriv(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """ẋ as a list (``euler_deriv``); ``u`` = (T, τρ, τχ, τη FLU, h_r z up, wind ENU (3))."""
        return euler_deriv(t, np.asarray(x, dtype=float), np.asarray(u, dtype=float), self._params).tolist()

    def step(self, t: float, h: float, thrust: float, tx: float, ty: float, tz: float,
             h_rotor: float, wind_n: float, wind_e: float, wind_d: float) -> None:
        """Advance one step ``h`` with the wrench held; inputs in the wire frames (see ``Plant``,
        ``euler_advance``)."""
        euler_advance(t, h, self.x, self._u, self._params, self._gf, self.flags, thrust, tx, ty, tz, h_rotor,
                      wind_n, wind_e, wind_d)

    def ned_frd(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(p_ned, v_ned, q FRD→NED (w,x,y,z), ω FRD) as tuples of floats."""
        px, py, pz, vx, vy, vz, r, p, y, rd, pd, yd = self.x.tolist()
        q = q_ned_frd_from_enu_flu_f(*q_from_euler_f(r, p, y))
        cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        wx = rd - sp * yd                       # body rates FLU from Euler rates (Z-Y-X kinematics)
        wy = cr * pd + sr * cp * yd
        wz = -sr * pd + cr * cp * yd
        return (py, px, -pz), (vy, vx, -vz), q, (wx, -wy, -wz)

    def euler_enu(self) -> tuple[float, float, float]:
        """(ρ, χ, η) [rad], the model's own Euler angles (FLU→ENU)."""
        x = self.x
        return (float(x[6]), float(x[7]), float(x[8]))
