"""One controller step as one compiled kernel: position law → cascade (eqs. 49–51) → command filter
→ attitude law (actuator mode) → saturation → HGDO feed (eq. 18), over the controller's buffers.

World ENU, body FLU, Z-Y-X Euler angles; buffers and slots as in ``cascade_controller``. The laws
are the modules' own kernels (``afsmc``, ``rfbl``, ``nftsmc``), chosen by ``law``
(``cascade_controller.LAW_*``); nothing here computes an equation of its own.
"""

from __future__ import annotations

import numpy as np

from companion.control.afsmc import afsmc_attitude, afsmc_feed, afsmc_position
from companion.control.base import euler_rates_from_body_rates, seg, wrap_pi
from companion.control.cascade_controller import (
    LAW_AFSMC, LAW_RFBL, O_S1, O_S2, S_CF_ACC, S_CF_V, S_CF_X, S_LAW_G1, S_LAW_G2, S_LAW_OUT,
    cascade_attitude_command, cascade_setpoint, cascade_torque, report_law,
)
from companion.control.nftsmc import nftsmc_attitude_law, nftsmc_position_law
from companion.control.rfbl import rfbl_attitude_law, rfbl_position_law
from mavlink_defs.jit import njit

__all__ = ["cascade_step"]


@njit
def _position(law: int, p: tuple, v: tuple, rp: np.ndarray, rv: np.ndarray, ra: np.ndarray, X: np.ndarray,
              P: np.ndarray, L: np.ndarray, o: np.ndarray) -> tuple:
    """u_tr [N] ENU of ``law``'s position law (internals s1, … into ``o``)."""
    if law == LAW_AFSMC:
        return afsmc_position(p, v, rp, rv, ra, X, P, L, o)
    out = seg(X, L, S_LAW_OUT)
    if law == LAW_RFBL:
        rfbl_position_law(p, v, rp, rv, ra, seg(P, L, S_LAW_G1), out)
    else:
        nftsmc_position_law(p, v, rp, rv, ra, seg(P, L, S_LAW_G1), out)
    return report_law(out, o, O_S1)


@njit
def _attitude(law: int, eta: tuple, eta_dot: tuple, X: np.ndarray, P: np.ndarray, L: np.ndarray,
              o: np.ndarray) -> tuple:
    """u_r [N·m] FLU of ``law``'s attitude law toward the command filter's output (in ``X``)."""
    fx, fv, fa = seg(X, L, S_CF_X), seg(X, L, S_CF_V), seg(X, L, S_CF_ACC)
    ed, edd, eddd = (fx[0], fx[1], wrap_pi(fx[2])), (fv[0], fv[1], fv[2]), (fa[0], fa[1], fa[2])
    if law == LAW_AFSMC:
        return afsmc_attitude(eta, eta_dot, ed, edd, eddd, X, P, L, o)
    out = seg(X, L, S_LAW_OUT)
    if law == LAW_RFBL:
        rfbl_attitude_law(eta, eta_dot, ed, edd, eddd, seg(P, L, S_LAW_G2), out)
    else:
        nftsmc_attitude_law(eta, eta_dot, ed, edd, eddd, seg(P, L, S_LAW_G2), out)
    return report_law(out, o, O_S2)


@njit
def cascade_step(law: int, actuator: bool, p: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray,
                 eu: np.ndarray, rp: np.ndarray, rv: np.ndarray, ra: np.ndarray, yaw_ref: float, landed: bool,
                 X: np.ndarray, P: np.ndarray, L: np.ndarray, o: np.ndarray) -> None:
    """One step of controller ``law`` (module doc); the command and internals go into ``o``.

    Measured p [m], v [m/s] ENU, q (w, x, y, z) FLU → ENU, ω [rad/s] FLU, Euler angles [rad];
    desired ω_d, ω̇_d, ω̈_d (3,) and η_d [rad]; ``landed``: level attitude (no horizontal force)
    until lift-off (PX4 smooth takeoff). ``X`` is updated in place.
    """
    eta = (eu[0], eu[1], eu[2])
    eta_dot = euler_rates_from_body_rates(eu[0], eu[1], w[0], w[1], w[2])
    vt = (v[0], v[1], v[2])
    ux, uy, uz = _position(law, (p[0], p[1], p[2]), vt, rp, rv, ra, X, P, L, o)
    if landed:
        ux = uy = 0.0
    thrust_raw, thrust, roll_d, pitch_d, yaw_d = cascade_setpoint(ux, uy, uz, yaw_ref, p, rp, eu, X, P, L, o)
    torque = (0.0, 0.0, 0.0)
    if actuator:
        tr, tp, ty = _attitude(law, eta, eta_dot, X, P, L, o)
        torque = cascade_torque(thrust_raw, thrust, tr, tp, ty, P, L, o)
    else:
        cascade_attitude_command(thrust_raw, thrust, roll_d, pitch_d, yaw_d, X, L, o)
    if law == LAW_AFSMC:
        afsmc_feed(vt, eta_dot, q, thrust, torque, actuator, X, P, L)
