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
from companion.control._loop import CascadeController
from companion.control.base import Limits, NominalModel, State

__all__ = ["RFBL", "RFBLGains"]


def _sat(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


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

    def __init__(self, model: NominalModel, gains: RFBLGains, limits: Limits, mode: str = "actuator",
                 rate_hz: float = 500.0, *, name: str = "rfbl") -> None:
        super().__init__(name, model, limits, mode, rate_hz, gains.filter_wn, gains.filter_zeta)
        self.gains = gains
        self._c_pos = gains.kp_pos / gains.kd_pos if gains.kd_pos > 0 else 0.0
        self._c_att = gains.kp_att / gains.kd_att if gains.kd_att > 0 else 0.0
        self._drag = tuple(model.drag_linear)
        self._rdrag = tuple(model.drag_rotational)

    def _reset_laws(self, state: State, eta_dot) -> None:
        pass

    def _position_law(self, p, v, ref, ix):
        G = self.gains
        m0, c, ip = self.m0, self._c_pos, 1.0 / G.phi_pos
        out = []
        s = []
        for i in range(3):
            e = p[i] - float(ref.p[i])
            ed = v[i] - float(ref.v[i])
            sig = ed + c * e
            kr = G.krob_pos if (i < 2 or G.krob_z is None) else G.krob_z
            acc = float(ref.a[i]) - G.kd_pos * ed - G.kp_pos * e - kr * _sat(sig * ip)
            out.append(m0 * acc + self._drag[i] * v[i])
            s.append(sig)
        out[2] += m0 * self.g
        ix["s1"] = np.array(s)
        return out[0], out[1], out[2]

    def _attitude_law(self, eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, ix):
        G = self.gains
        z4, z7, z10 = self._zeta_gyro
        rd, pd, yd = eta_dot
        kbar = (pd * yd * z4, rd * yd * z7, rd * pd * z10)
        c, ip = self._c_att, 1.0 / G.phi_att
        out, s = [], []
        for i in range(3):
            e = eta[i] - eta_d[i]
            if i == 2:
                e = (e + math.pi) % (2.0 * math.pi) - math.pi
            ed = eta_dot[i] - eta_d_dot[i]
            sig = ed + c * e
            acc = eta_d_ddot[i] - G.kd_att * ed - G.kp_att * e - G.krob_att * _sat(sig * ip) - kbar[i]
            out.append(self.J0[i] * acc + self._rdrag[i] * eta_dot[i])
            s.append(sig)
        ix["s2"] = np.array(s)
        return out[0], out[1], out[2]
