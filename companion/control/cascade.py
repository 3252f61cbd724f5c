"""Position → attitude cascade, paper eqs. (49)–(51), robust form (DESIGN §6).

The virtual control u_tr = [U_x, U_y, U_z] [N] (world ENU, eq. 8) gives the collective thrust
u1 = ‖u_tr‖ (eq. 49) and the desired roll ρ_d (eq. 50) and pitch χ_d (eq. 51) for a desired
yaw η_d, Z-Y-X Euler angles of the FLU → ENU attitude. Equivalent to PX4's body-z-to-attitude
construction. Compiled kernels (``mavlink_defs.jit``), called by the controllers' step kernel.
"""

from __future__ import annotations

import math

from mavlink_defs.jit import njit

__all__ = ["thrust_attitude_from_force", "tilt_limit", "py_hypot"]


@njit
def _two_product_low(x: float, y: float, hi: float) -> float:
    """x·y − hi exactly, for hi = fl(x·y) (Veltkamp split, Dekker's product; no FMA needed)."""
    c = 134217729.0                       # 2**27 + 1
    t = c * x
    xh = t - (t - x)
    xl = x - xh
    t = c * y
    yh = t - (t - y)
    yl = y - yh
    return ((xh * yh - hi) + xh * yl + xl * yh) + xl * yl


@njit
def py_hypot(x: float, y: float) -> float:
    """√(x² + y²) exactly as CPython's ``math.hypot`` computes it (its ``vector_norm``).

    numba's ``math.hypot`` is libm's, which differs from CPython's in the last bit for about
    0.2 % of inputs; the tilt limit was Python, so its kernel keeps CPython's numbers.
    """
    ax, ay = abs(x), abs(y)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    m = ax if ax > ay else ay
    if m == 0.0:
        return m
    e = math.frexp(m)[1]
    if e < -1023:                         # subnormal: scale up first (ldexp(1, −e) would overflow)
        d = 2.2250738585072014e-308
        return d * py_hypot(ax / d, ay / d)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for a in (ax * scale, ay * scale):
        hi = a * a
        s = csum + hi
        frac1 += _two_product_low(a, a, hi)
        frac2 += (csum - s) + hi
        csum = s
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi = -h * h
    s = csum + hi
    frac1 += _two_product_low(-h, h, hi)
    frac2 += (csum - s) + hi
    csum = s
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)     # differential correction
    return h / scale


@njit
def tilt_limit(ux: float, uy: float, uz: float, tilt_max: float, uz_min: float
               ) -> tuple[float, float, float]:
    """Clamp the force vector to U_z ≥ uz_min and a tilt ≤ tilt_max from +z (ENU) [N].

    The vertical component is kept and the horizontal one shortened (PX4's priority: altitude
    first).
    """
    if uz < uz_min:
        uz = uz_min
    hmax = uz * math.tan(tilt_max)
    hn = py_hypot(ux, uy)
    if hn > hmax:
        k = hmax / hn
        ux, uy = ux * k, uy * k
    return ux, uy, uz


@njit
def thrust_attitude_from_force(ux: float, uy: float, uz: float, yaw_d: float
                               ) -> tuple[float, float, float]:
    """Eqs. 49–51: (u1 [N], ρ_d [rad], χ_d [rad]) from u_tr (ENU) [N] and η_d [rad].

    Parameters
    ----------
    ux, uy, uz : float
        Virtual control u_tr [N], world ENU; the caller ensures uz > 0 (``tilt_limit``).
    yaw_d : float
        Desired yaw η_d [rad].

    Notes
    -----
    Eq. 50 with its arcsin argument clipped to [−1, 1]; eq. 51 as atan2 (U_z > 0 keeps it on
    the upright branch); ‖u_tr‖ > 0 is guarded by a 1e-9 N floor.
    """
    u1 = math.sqrt(ux * ux + uy * uy + uz * uz)          # eq. 49
    sy, cy = math.sin(yaw_d), math.cos(yaw_d)
    arg = (ux * sy - uy * cy) / max(u1, 1e-9)
    arg = 1.0 if arg > 1.0 else (-1.0 if arg < -1.0 else arg)
    roll_d = math.asin(arg)                               # eq. 50
    pitch_d = math.atan2(ux * cy + uy * sy, uz)           # eq. 51
    return u1, roll_d, pitch_d
