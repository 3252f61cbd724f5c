"""RFBL baseline: robust feedback linearisation (Mokhtari, Benallegue & Daachi, 2005,
"Robust feedback linearization and GH∞ controller for a quadrotor unmanned aerial vehicle",
IROS) — feedback linearisation with PD error dynamics plus a saturated robust term, no
integral action, through the same eq. 49–51 cascade.

World ENU, body FLU, Z-Y-X Euler angles. σ = ė + (kp/kd)·e, sat(·) = clip(·, −1, 1).
    u_tr = m0·(ω̈_d − kd ė − kp e − krob·sat(σ/φ) + g e3) + Φ v            (nominal drag cancelled)
    (krob on z may differ from x, y: ``krob_z``; thrust acts on z directly, x, y through the attitude)
    u_r  = J0·(p̈_d − kd ė_p − kp e_p − krob·sat(σ_p/φ_p) − K̄) + Φ_rot ṗ
"""

from __future__ import annotations

import math

import numpy as np

from companion.config import RFBLGains
from companion.control.cascade_controller import LAW_RFBL, CascadeController
from companion.control.base import Limits, NominalModel
from mavlink_defs.jit import njit

__all__ = ["RFBL", "RFBLGains", "rfbl_position_law", "rfbl_attitude_law"]


@njit
def _sat(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


@njit
def rfbl_position_law(p: tuple, v: tuple, rp: np.ndarray, rv: np.ndarray, ra: np.ndarray, G: np.ndarray,
                      out: np.ndarray) -> None:
    """u_tr [N] ENU (module doc) into ``out[0:3]``, σ into ``out[3:6]``.

    ``G`` = (kp, kd, kp/kd, k_rob x/y, k_rob z, 1/φ, m0, g, Φ (3)).
    """
    for i in range(3):
        e = p[i] - rp[i]
        ed = v[i] - rv[i]
        sig = ed + G[2] * e
        kr = G[3] if i < 2 else G[4]
        acc = ra[i] - G[1] * ed - G[0] * e - kr * _sat(sig * G[5])
        out[i] = G[6] * acc + G[8 + i] * v[i]
        out[3 + i] = sig
    out[2] += G[6] * G[7]


@njit
def rfbl_attitude_law(eta: tuple, eta_dot: tuple, eta_d: tuple, eta_d_dot: tuple, eta_d_ddot: tuple,
                      G: np.ndarray, out: np.ndarray) -> None:
    """u_r [N·m] FLU (module doc) into ``out[0:3]``, σ_p into ``out[3:6]``.

    ``G`` = (kp, kd, kp/kd, k_rob, 1/φ, J0 (3), ζ4, ζ7, ζ10, Φ_rot (3)).
    """
    rd, pd, yd = eta_dot
    kbar = (pd * yd * G[8], rd * yd * G[9], rd * pd * G[10])
    for i in range(3):
        e = eta[i] - eta_d[i]
        if i == 2:
            e = (e + math.pi) % (2.0 * math.pi) - math.pi
        ed = eta_dot[i] - eta_d_dot[i]
        sig = ed + G[2] * e
        acc = eta_d_ddot[i] - G[1] * ed - G[0] * e - G[3] * _sat(sig * G[4]) - kbar[i]
        out[i] = G[5 + i] * acc + G[11 + i] * eta_dot[i]
        out[3 + i] = sig


class RFBL(CascadeController):
    """Robust feedback linearisation, position and attitude (see module doc).

    Parameters
    ----------
    model : NominalModel
        Nominal model.
    gains : RFBLGains
        Gains (table "rfbl").
    limits : Limits
        Saturation and tilt limit.
    mode : str
        "actuator" or "attitude".
    rate_hz : float
        Call rate [Hz].
    name : str
        Registry name.
    """

    _LAW = LAW_RFBL

    def __init__(self, model: NominalModel, gains: RFBLGains, limits: Limits, mode: str = "actuator",
                 rate_hz: float = 500.0, *, name: str = "rfbl") -> None:
        super().__init__(name, model, limits, mode, rate_hz, gains.filter_wn, gains.filter_zeta)
        self.gains = gains
        G = gains
        c_pos = G.kp_pos / G.kd_pos if G.kd_pos > 0 else 0.0
        c_att = G.kp_att / G.kd_att if G.kd_att > 0 else 0.0
        kz = G.krob_pos if G.krob_z is None else G.krob_z
        self._g1 = np.array([G.kp_pos, G.kd_pos, c_pos, G.krob_pos, kz, 1.0 / G.phi_pos, self.m0, self.g,
                             *model.drag_linear], dtype=float)
        self._g2 = np.array([G.kp_att, G.kd_att, c_att, G.krob_att, 1.0 / G.phi_att, *self.J0, *self._zeta_gyro,
                             *model.drag_rotational], dtype=float)
        self._out = np.zeros(6)
        self._bind([(self, "_out")], [(self, "_g1"), (self, "_g2")])
