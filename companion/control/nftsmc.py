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
from companion.control.cascade_controller import LAW_NFTSMC, CascadeController
from companion.control.base import Limits, NominalModel
from mavlink_defs.jit import njit

__all__ = ["NFTSMC", "NFTSMCGains", "nftsmc_accel", "nftsmc_position_law", "nftsmc_attitude_law"]


@njit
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


@njit
def nftsmc_position_law(p: tuple, v: tuple, rp: np.ndarray, rv: np.ndarray, ra: np.ndarray, G: np.ndarray,
                        out: np.ndarray) -> None:
    """u_tr [N] ENU (module doc) into ``out[0:3]``, s into ``out[3:6]``.

    ``G`` = (α, β, γ, p/q, k_reach x/y, k_reach z, k_lin, 1/φ, m0, g, Φ (3)).
    """
    for i in range(3):
        kr = G[4] if i < 2 else G[5]
        acc, si = nftsmc_accel(p[i] - rp[i], v[i] - rv[i], G[0], G[1], G[2], G[3], kr, G[6], G[7])
        out[i] = G[8] * (ra[i] + acc) + G[10 + i] * v[i]
        out[3 + i] = si
    out[2] += G[8] * G[9]


@njit
def nftsmc_attitude_law(eta: tuple, eta_dot: tuple, eta_d: tuple, eta_d_dot: tuple, eta_d_ddot: tuple,
                        G: np.ndarray, out: np.ndarray) -> None:
    """u_r [N·m] FLU (module doc) into ``out[0:3]``, s into ``out[3:6]``.

    ``G`` = (α, β, γ, p/q, k_reach, k_lin, 1/φ, J0 (3), ζ4, ζ7, ζ10, Φ_rot (3)).
    """
    rd, pd, yd = eta_dot
    kbar = (pd * yd * G[10], rd * yd * G[11], rd * pd * G[12])
    for i in range(3):
        e = eta[i] - eta_d[i]
        if i == 2:
            e = (e + math.pi) % (2.0 * math.pi) - math.pi
        acc, si = nftsmc_accel(e, eta_dot[i] - eta_d_dot[i], G[0], G[1], G[2], G[3], G[4], G[5], G[6])
        out[i] = G[7 + i] * (eta_d_ddot[i] + acc - kbar[i]) + G[13 + i] * eta_dot[i]
        out[3 + i] = si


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

    _LAW = LAW_NFTSMC

    def __init__(self, model: NominalModel, gains: NFTSMCGains, limits: Limits, mode: str = "actuator",
                 rate_hz: float = 500.0, *, name: str = "nftsmc") -> None:
        super().__init__(name, model, limits, mode, rate_hz, gains.filter_wn, gains.filter_zeta)
        if not (1.0 < gains.pq_pos < 2.0 and gains.gamma_pos > gains.pq_pos
                and 1.0 < gains.pq_att < 2.0 and gains.gamma_att > gains.pq_att):
            raise ValueError("NFTSMC needs 1 < p/q < 2 and γ > p/q (Yang & Yang 2011)")
        self.gains = gains
        G = gains
        kz = G.kreach_pos if G.kreach_z is None else G.kreach_z
        self._g1 = np.array([G.alpha_pos, G.beta_pos, G.gamma_pos, G.pq_pos, G.kreach_pos, kz, G.klin_pos,
                             1.0 / G.phi_pos, self.m0, self.g, *model.drag_linear], dtype=float)
        self._g2 = np.array([G.alpha_att, G.beta_att, G.gamma_att, G.pq_att, G.kreach_att, G.klin_att,
                             1.0 / G.phi_att, *self.J0, *self._zeta_gyro, *model.drag_rotational], dtype=float)
        self._out = np.zeros(6)
        self._bind([(self, "_out")], [(self, "_g1"), (self, "_g2")])
