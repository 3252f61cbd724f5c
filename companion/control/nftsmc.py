"""NFTSMC baseline: nonsingular fast terminal sliding mode (Yang & Yang, 2011, "Nonsingular
fast terminal sliding-mode control for nonlinear dynamical systems", Int. J. Robust Nonlinear
Control 21(16)), per axis, through the same eq. 49–51 cascade.

World ENU, body FLU, Z-Y-X Euler angles. Per axis with error e, ė (ë = commanded acceleration):
    s = e + |e|^γ sgn(e)/α + |ė|^(p/q) sgn(ė)/β,      1 < p/q < 2, γ > p/q
    ë_cmd = −(β q/p) |ė|^(2−p/q) sgn(ė) (1 + (γ/α)|e|^(γ−1)) − krob·sat(s/φ) − klin·s
(the equivalent control of ṡ = 0 plus a boundary-layer reaching law; krob on z may differ:
``kreach_z``), then
    u_tr = m0 (ω̈_d + ë_cmd + g e3) + Φ v,   u_r = J0 (p̈_d + ë_cmd − K̄) + Φ_rot ṗ.
"""

from __future__ import annotations

import math

import numpy as np

from companion.config import NFTSMCGains
from companion.control._loop import CascadeController
from companion.control.base import Limits, NominalModel, State

__all__ = ["NFTSMC", "NFTSMCGains", "nftsmc_accel"]


def nftsmc_accel(e: float, ed: float, alpha: float, beta: float, gamma: float, pq: float,
                 krob: float, klin: float, inv_phi: float) -> tuple[float, float]:
    """(ë_cmd [units/s²], s) of the NFTSMC law for one axis (see module doc)."""
    ae, aed = abs(e), abs(ed)
    sge = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
    sgd = 1.0 if ed > 0 else (-1.0 if ed < 0 else 0.0)
    s = e + (ae ** gamma) * sge / alpha + (aed ** pq) * sgd / beta
    eq = -(beta / pq) * (aed ** (2.0 - pq)) * sgd * (1.0 + (gamma / alpha) * ae ** (gamma - 1.0))
    x = s * inv_phi
    sat = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
    return eq - krob * sat - klin * s, s


class NFTSMC(CascadeController):
    """Nonsingular fast terminal SMC, position and attitude (see module doc).

    Parameters
    ----------
    model : NominalModel
        Nominal model.
    gains : NFTSMCGains
        Gains (table "nftsmc").
    limits : Limits
        Saturation and tilt limit.
    mode : str
        "actuator" or "attitude".
    rate_hz : float
        Call rate [Hz].
    name : str
        Registry name.

    Notes
    -----
    The reaching term is applied to ë directly (not scaled by |ė|^(1−p/q)), the usual
    boundary-layer implementation that avoids the law's singular gain at ė = 0.
    """

    def __init__(self, model: NominalModel, gains: NFTSMCGains, limits: Limits, mode: str = "actuator",
                 rate_hz: float = 500.0, *, name: str = "nftsmc") -> None:
        super().__init__(name, model, limits, mode, rate_hz, gains.filter_wn, gains.filter_zeta)
        if not (1.0 < gains.pq_pos < 2.0 and gains.gamma_pos > gains.pq_pos
                and 1.0 < gains.pq_att < 2.0 and gains.gamma_att > gains.pq_att):
            raise ValueError("NFTSMC needs 1 < p/q < 2 and γ > p/q (Yang & Yang 2011)")
        self.gains = gains
        self._drag = tuple(model.drag_linear)
        self._rdrag = tuple(model.drag_rotational)

    def _reset_laws(self, state: State, eta_dot) -> None:
        pass

    def _position_law(self, p, v, ref, ix):
        G = self.gains
        out, s = [], []
        iphi = 1.0 / G.phi_pos
        for i in range(3):
            kr = G.kreach_pos if (i < 2 or G.kreach_z is None) else G.kreach_z
            acc, si = nftsmc_accel(p[i] - float(ref.p[i]), v[i] - float(ref.v[i]), G.alpha_pos, G.beta_pos,
                                   G.gamma_pos, G.pq_pos, kr, G.klin_pos, iphi)
            out.append(self.m0 * (float(ref.a[i]) + acc) + self._drag[i] * v[i])
            s.append(si)
        out[2] += self.m0 * self.g
        ix["s1"] = np.array(s)
        return out[0], out[1], out[2]

    def _attitude_law(self, eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, ix):
        G = self.gains
        z4, z7, z10 = self._zeta_gyro
        rd, pd, yd = eta_dot
        kbar = (pd * yd * z4, rd * yd * z7, rd * pd * z10)
        iphi = 1.0 / G.phi_att
        out, s = [], []
        for i in range(3):
            e = eta[i] - eta_d[i]
            if i == 2:
                e = (e + math.pi) % (2.0 * math.pi) - math.pi
            acc, si = nftsmc_accel(e, eta_dot[i] - eta_d_dot[i], G.alpha_att, G.beta_att, G.gamma_att,
                                   G.pq_att, G.kreach_att, G.klin_att, iphi)
            out.append(self.J0[i] * (eta_d_ddot[i] + acc - kbar[i]) + self._rdrag[i] * eta_dot[i])
            s.append(si)
        ix["s2"] = np.array(s)
        return out[0], out[1], out[2]
