"""Shared skeleton of every controller: position law → cascade (eqs. 49–51) → attitude law.

Frames: world ENU, body FLU, Z-Y-X Euler angles (ρ, χ, η). Subclasses supply the position law
(virtual control u_tr [N], eq. 34 top row or a baseline's) and the attitude law (u_r [N·m],
eq. 34 bottom row or a baseline's) and see the applied (saturated) command afterwards.
Plain-float arithmetic: the step is on the hot path (≤ 30 µs goal).
"""

from __future__ import annotations

import math

import numpy as np

from companion.control.base import (
    MODES, Limits, NominalModel, StepResult, body_rates_from_euler_rates,
    euler_rates_from_body_rates,
)
from companion.control.cascade import thrust_attitude_from_force, tilt_limit
from companion.control.command_filter import CommandFilter
from companion.types import AttitudeCommand, Reference, State, WrenchCommand

__all__ = ["CascadeController"]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _quat_from_euler(r: float, p: float, y: float) -> np.ndarray:
    r, p, y = 0.5 * r, 0.5 * p, 0.5 * y
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


class CascadeController:
    """Base class: one ``step`` = position law, cascade, (actuator mode) attitude law, saturation.

    Parameters
    ----------
    name : str
        Registry name.
    model : NominalModel
        Nominal vehicle model (never the true plant).
    limits : Limits
        Output saturation and tilt limit.
    mode : str
        "actuator" (returns ``WrenchCommand``) or "attitude" (returns ``AttitudeCommand``).
    rate_hz : float
        Call rate [Hz]; every internal filter is discretised for h = 1/rate_hz.
    filter_wn, filter_zeta : float
        Command filter ωn [rad/s], ζ for the desired attitude (DESIGN §6).
    """

    def __init__(self, name: str, model: NominalModel, limits: Limits, mode: str, rate_hz: float,
                 filter_wn: float, filter_zeta: float) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.name, self.model, self.limits, self.mode = name, model, limits, mode
        self.rate_hz = float(rate_hz)
        self.h = 1.0 / self.rate_hz
        self.m0 = model.mass
        self.J0 = tuple(model.inertia)
        self.g = model.g
        Ix, Iy, Iz = self.J0
        self._zeta_gyro = ((Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz)   # ζ4, ζ7, ζ10
        self.cmd_filter = CommandFilter(filter_wn, filter_zeta, self.h, 3, wrap=(False, False, True))
        self._uz_min = 0.05 * self.m0 * self.g      # keep U_z > 0 (eq. 51)
        self._tmax, self._tmin = limits.thrust_max, limits.thrust_min
        self._qmax = tuple(limits.torque_max)
        self._tilt = limits.tilt_max
        self._bz_prev = (0.0, 0.0, 1.0)

    # --- hooks -------------------------------------------------------------------------
    def _reset_laws(self, state: State, eta_dot: tuple[float, float, float]) -> None:
        raise NotImplementedError

    def _position_law(self, p, v, ref: Reference, ix: dict) -> tuple[float, float, float]:
        """Virtual control u_tr (ENU) [N] before saturation."""
        raise NotImplementedError

    def _attitude_law(self, eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, ix: dict
                      ) -> tuple[float, float, float]:
        """Torque u_r (FLU) [N·m] before saturation."""
        raise NotImplementedError

    def _on_ground(self, state: State, eta_dot) -> None:
        """Called each step while ``state.landed``: hold integrators (PX4 resets them when landed)."""

    def _applied(self, v, eta_dot, bz, thrust: float, torque: tuple[float, float, float] | None) -> None:
        """Called with the applied (saturated) command; HGDO feeding goes here."""

    # --- contract ------------------------------------------------------------------------
    def reset(self, state: State) -> None:
        """Initialise filters and observers from the first state."""
        r, pch, y = (float(a) for a in state.euler)
        w = state.omega
        eta_dot = euler_rates_from_body_rates(r, pch, float(w[0]), float(w[1]), float(w[2]))
        self.cmd_filter.reset((r, pch, y))
        self._reset_laws(state, eta_dot)
        self._started = True

    def step(self, t: float, state: State, ref: Reference) -> StepResult:
        """One control step (see class doc); ``internals`` as listed in ``base.StepResult``."""
        if not getattr(self, "_started", False):
            self.reset(state)
        p = state.p
        v = state.v
        q = state.q
        w = state.omega
        eu = state.euler
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
        qw, qx, qy, qz = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        roll, pitch, yaw = float(eu[0]), float(eu[1]), float(eu[2])
        eta_dot = euler_rates_from_body_rates(roll, pitch, float(w[0]), float(w[1]), float(w[2]))
        bz = (2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        ix: dict = {}
        if state.landed:
            self._on_ground(state, eta_dot)

        ux, uy, uz = self._position_law((px, py, pz), (vx, vy, vz), ref, ix)
        if state.landed:
            ux = uy = 0.0        # on the ground: level attitude until lift-off (PX4 smooth takeoff)
        # cascade, eqs. 49–51, robust form
        thrust_raw = math.sqrt(ux * ux + uy * uy + uz * uz)
        lx, ly, lz = tilt_limit(ux, uy, uz, self._tilt, self._uz_min)
        u1, roll_d, pitch_d = thrust_attitude_from_force(lx, ly, lz, ref.yaw)
        thrust = self._tmin if u1 < self._tmin else (self._tmax if u1 > self._tmax else u1)
        yaw_d = _wrap(ref.yaw)
        (er, ep, ey), (erd, epd, eyd), (err, epp, eyy) = self.cmd_filter.step((roll_d, pitch_d, yaw_d))
        ix["p_d"] = np.array([ref.p[0], ref.p[1], ref.p[2]])
        ix["e_p"] = np.array([px - ref.p[0], py - ref.p[1], pz - ref.p[2]])
        ix["euler_d"] = np.array([roll_d, pitch_d, yaw_d])
        ix["euler_d_filt"] = np.array([er, ep, ey])
        ix["e_eta"] = np.array([roll - roll_d, pitch - pitch_d, _wrap(yaw - yaw_d)])
        ix["u_tr"] = np.array([ux, uy, uz])

        if self.mode == "actuator":
            tr, tp, ty = self._attitude_law((roll, pitch, yaw), eta_dot, (er, ep, _wrap(ey)),
                                            (erd, epd, eyd), (err, epp, eyy), ix)
            qm = self._qmax
            sr = qm[0] if tr > qm[0] else (-qm[0] if tr < -qm[0] else tr)
            sp = qm[1] if tp > qm[1] else (-qm[1] if tp < -qm[1] else tp)
            sy = qm[2] if ty > qm[2] else (-qm[2] if ty < -qm[2] else ty)
            self._applied((vx, vy, vz), eta_dot, bz, thrust, (sr, sp, sy))
            ix["u_raw"] = np.array([thrust_raw, tr, tp, ty])
            ix["u_sat"] = np.array([thrust, sr, sp, sy])
            cmd = WrenchCommand(thrust=thrust, torque=np.array([sr, sp, sy]))
        else:
            self._applied((vx, vy, vz), eta_dot, bz, thrust, None)
            ff = body_rates_from_euler_rates(er, ep, erd, epd, eyd)
            ix["u_raw"] = np.array([thrust_raw, 0.0, 0.0, 0.0])
            ix["u_sat"] = np.array([thrust, 0.0, 0.0, 0.0])
            cmd = AttitudeCommand(q_d=_quat_from_euler(roll_d, pitch_d, yaw_d), thrust=thrust,
                                  rate_ff=np.array(ff))
        for k in ("beta_hat1", "beta_hat2"):
            ix.setdefault(k, 0.0)
        for k in ("s1", "s2", "d_hat1", "d_hat2"):
            ix.setdefault(k, np.zeros(3))
        return StepResult(command=cmd, internals=ix)
