"""Steady wind + Dryden turbulence (MIL-F-8785C low-altitude scales), numpy/scipy only, seeded.

The turbulence is three shaping filters driven by unit white noise, discretised *exactly*
(zero-order hold of the state transition, Van Loan for the noise covariance), so its variance
is σ² at any step size:

- longitudinal u: first order, H_u(s) = σ_u √(2τ_u) / (1 + τ_u s)
- lateral v, vertical w: H(s) = σ √τ (1 + √3 τ s) / (1 + τ s)²  (MIL-F-8785C shape)

with τ = L / V. Scales at the reference altitude h (MIL-F-8785C, h in ft, h < 1000 ft):
L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h, σ_w = σ_u (0.177 + 0.000823 h)^0.4, σ_v = σ_u.
The gains are normalised so that each component's stationary standard deviation is exactly σ
(the handbook's √(L/πV) factor belongs to its one-sided PSD convention; the variance is what
matters). Deviation: V = max(|steady wind|, min_airspeed) is a constant, not the vehicle's
airspeed — a hovering quadrotor has V ≈ 0, where the frozen-turbulence filters are singular.
u is along the steady wind's horizontal direction (north if calm), v horizontal to its right,
w down.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.linalg import expm

__all__ = ["WindModel", "dryden_scales"]

_FT = 0.3048  # m per ft


def dryden_scales(altitude: float, sigma_u: float) -> tuple[float, float, float, float, float, float]:
    """MIL-F-8785C low-altitude (L_u, L_v, L_w) [m] and (σ_u, σ_v, σ_w) [m/s] at ``altitude`` [m]."""
    h_ft = max(altitude, 1.0) / _FT
    f = 0.177 + 0.000823 * h_ft
    lu = h_ft / f ** 1.2 * _FT
    lw = h_ft * _FT
    return lu, lu, lw, sigma_u, sigma_u, sigma_u * f ** 0.4


def _discretise(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH: (A_d, Cholesky factor of Q_d) for ẋ = A x + B η, η unit white noise (Van Loan)."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = b @ b.T
    m[n:, n:] = a.T
    e = expm(m * dt)
    ad = e[n:, n:].T
    qd = ad @ e[:n, n:]
    qd = 0.5 * (qd + qd.T)
    w, v = np.linalg.eigh(qd)
    return ad, v @ np.diag(np.sqrt(np.clip(w, 0.0, None)))   # L Lᵀ = Q_d, robust if rank-deficient


class WindModel:
    """Wind at the vehicle, NED [m/s], advanced once per physics step.

    Parameters
    ----------
    steady_enu : sequence of 3 float [m/s], the mean wind (ENU, converted to NED inside).
    turbulence : "none" | "dryden".
    sigma_u : float [m/s], longitudinal turbulence intensity at ``altitude``.
    altitude : float [m], reference altitude of the Dryden scales.
    min_airspeed : float [m/s], floor of V in τ = L / V.
    dt : float [s], physics step.
    update_hz : float, rate the turbulence is advanced at (held in between); the Dryden
        bandwidths V/L are below 1 Hz here, so 100 Hz loses nothing and saves the physics loop.
    rng : np.random.Generator, the wind's own stream.

    Attributes
    ----------
    ned : tuple of 3 float, current wind NED [m/s] (held over the next step).
    """

    _BLOCK = 4096

    def __init__(self, *, steady_enu: Sequence[float], turbulence: str, sigma_u: float, altitude: float,
                 min_airspeed: float, dt: float, rng: np.random.Generator, update_hz: float = 100.0) -> None:
        e, n, u = (float(c) for c in steady_enu)
        self.steady_ned = (n, e, -u)
        self.ned = self.steady_ned
        self._rng = rng
        self.gust_ned = (0.0, 0.0, 0.0)
        self._every = max(1, int(round(1.0 / (update_hz * dt))))
        self._count = 0
        dt = dt * self._every
        self.turbulent = turbulence == "dryden" and sigma_u > 0.0
        if not self.turbulent:
            return
        vh = math.hypot(n, e)
        self._dir = (n / vh, e / vh) if vh > 1e-6 else (1.0, 0.0)
        V = max(math.sqrt(n * n + e * e + u * u), min_airspeed)
        lu, lv, lw, su, sv, sw = dryden_scales(altitude, sigma_u)
        self.scales = (lu, lv, lw, su, sv, sw)
        tu = lu / V
        self._au = math.exp(-dt / tu)
        self._bu = su * math.sqrt(1.0 - self._au * self._au)   # exact AR(1): stationary σ_u
        self._v = self._second_order(lv / V, sv, dt)
        self._w = self._second_order(lw / V, sw, dt)
        self._xu = su * float(rng.standard_normal())          # start in the stationary distribution
        self._xv = self._stationary(lv / V, rng)
        self._xw = self._stationary(lw / V, rng)
        self._noise: list = []
        self._k = 0
        self._update_output()

    @staticmethod
    def _second_order(tau: float, sigma: float, dt: float) -> tuple:
        a = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
        b = np.array([[0.0], [1.0]])
        ad, l = _discretise(a, b, dt)
        c = sigma * math.sqrt(tau)                            # stationary σ of the output (see module doc)
        return (tuple(ad.ravel().tolist()), tuple(l.ravel().tolist()), c / tau ** 2, c * math.sqrt(3.0) / tau)

    @staticmethod
    def _stationary(tau: float, rng: np.random.Generator) -> list:
        # Stationary covariance of the controllable-canonical states: P solves A P + P Aᵀ + B Bᵀ = 0.
        from scipy.linalg import solve_continuous_lyapunov
        a = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
        p = solve_continuous_lyapunov(a, -np.array([[0.0, 0.0], [0.0, 1.0]]))
        return (np.linalg.cholesky(p) @ rng.standard_normal(2)).tolist()

    def _update_output(self) -> None:
        _, _, c1v, c2v = self._v
        _, _, c1w, c2w = self._w
        gu = self._xu
        gv = c1v * self._xv[0] + c2v * self._xv[1]
        gw = c1w * self._xw[0] + c2w * self._xw[1]
        dn, de = self._dir
        n, e, d = self.steady_ned
        self.gust_ned = (dn * gu - de * gv, de * gu + dn * gv, gw)
        self.ned = (n + self.gust_ned[0], e + self.gust_ned[1], d + gw)

    def step(self) -> tuple[float, float, float]:
        """Advance by one physics dt; returns the wind NED [m/s] (turbulence updated every few calls)."""
        if not self.turbulent:
            return self.ned
        c = self._count + 1
        if c < self._every:
            self._count = c
            return self.ned
        self._count = 0
        k = self._k
        if k + 5 > len(self._noise):
            self._noise = self._rng.standard_normal(5 * self._BLOCK).tolist()
            k = 0
        nz = self._noise
        self._k = k + 5
        self._xu = self._au * self._xu + self._bu * nz[k]
        (a0, a1, a2, a3), (l0, l1, l2, l3), _, _ = self._v
        x0, x1 = self._xv
        n0, n1 = nz[k + 1], nz[k + 2]
        self._xv = (a0 * x0 + a1 * x1 + l0 * n0 + l1 * n1, a2 * x0 + a3 * x1 + l2 * n0 + l3 * n1)
        (a0, a1, a2, a3), (l0, l1, l2, l3), _, _ = self._w
        x0, x1 = self._xw
        n0, n1 = nz[k + 3], nz[k + 4]
        self._xw = (a0 * x0 + a1 * x1 + l0 * n0 + l1 * n1, a2 * x0 + a3 * x1 + l2 * n0 + l3 * n1)
        self._update_output()
        return self.ned
