"""Shared skeleton of every controller: position law → cascade (eqs. 49–51) → attitude law.

Frames: world ENU, body FLU, Z-Y-X Euler angles (ρ, χ, η). Subclasses supply the position law
(virtual control u_tr [N], eq. 34 top row or a baseline's) and the attitude law (u_r [N·m],
eq. 34 bottom row or a baseline's) as compiled kernels; one ``step`` is one kernel call
(``companion.control.step.cascade_step``) over the controller's three arrays:

- ``X`` the mutable state (command filter, and the law's observers, memories, estimates),
- ``P`` the constants (filter matrix, limits, and the law's gains),
- ``L`` (k, 2) int64, the layout: row i = [start, stop) of slot i in ``X`` or ``P`` (``base.seg``).

The objects that own each piece (``CommandFilter``, ``HGDO``, ``FractionalIntegral``, …) keep
views of these buffers (``base.pack_arrays``), so they and the kernel see the same numbers. The
cascade's slots come first (``S_*``), the law's follow from ``N_SLOTS``. The step writes its
internals and command into a new (``N_OUT``,) buffer, laid out by the ``O_*`` offsets.
"""

from __future__ import annotations

import math

import numpy as np

from companion.control.base import (
    MODES, Internals, Limits, NominalModel, StepResult, body_rates_from_euler_rates,
    euler_rates_from_body_rates, pack_arrays, seg, wrap_pi,
)
from companion.control.cascade import thrust_attitude_from_force, tilt_limit
from companion.control.command_filter import CommandFilter, command_filter_step
from companion.types import AttitudeCommand, Reference, State, WrenchCommand
from mavlink_defs.jit import layout, njit

__all__ = ["CascadeController", "cascade_setpoint", "cascade_torque", "cascade_attitude_command",
           "quat_from_euler_zyx", "report_law", "N_SLOTS", "N_OUT", "LAW_AFSMC", "LAW_RFBL", "LAW_NFTSMC"]

# which laws ``step.cascade_step`` runs (a subclass's ``_LAW``)
LAW_AFSMC, LAW_RFBL, LAW_NFTSMC = 0, 1, 2
# slots of the cascade: state X (filter value, rate, acceleration, raw input), constants P
S_CF_X, S_CF_V, S_CF_ACC, S_CF_U, S_CF_M, S_CF_C, S_CF_WRAP, S_LIM = range(8)
N_SLOTS = 8
# a stateless law's slots (RFBL, NFTSMC): its output (u (3), s (3)) in X, its two gain vectors in P
S_LAW_OUT, S_LAW_G1, S_LAW_G2 = N_SLOTS, N_SLOTS + 1, N_SLOTS + 2
# ``S_LIM`` row: tilt_max [rad], U_z floor [N], thrust min, max [N], torque max (3) [N·m]
# output buffer: internals (3-vectors unless noted) and the command
O_PD, O_EP, O_EUD, O_EUF, O_EETA, O_UTR, O_URAW, O_USAT = 0, 3, 6, 9, 12, 15, 18, 22   # u_raw, u_sat (4,)
O_S1, O_S2, O_D1, O_D2, O_B1, O_B2, O_C1, O_C2 = 26, 29, 32, 35, 38, 39, 40, 41       # β̂, ‖χ‖²: scalars
O_QD, O_FF, N_OUT = 42, 46, 49                      # attitude mode: q_d (4,), rate_ff (3,)
_VECTORS = {"p_d": O_PD, "e_p": O_EP, "euler_d": O_EUD, "euler_d_filt": O_EUF, "e_eta": O_EETA, "u_tr": O_UTR,
            "s1": O_S1, "s2": O_S2, "d_hat1": O_D1, "d_hat2": O_D2}
_KEYS = {**{k: (a, a + 3) for k, a in _VECTORS.items()}, "u_raw": (O_URAW, O_URAW + 4),
         "u_sat": (O_USAT, O_USAT + 4), "beta_hat1": (O_B1, 0), "beta_hat2": (O_B2, 0), "chi_sq1": (O_C1, 0),
         "chi_sq2": (O_C2, 0)}


@njit
def quat_from_euler_zyx(r: float, p: float, y: float) -> tuple:
    """(w, x, y, z) of intrinsic Z-Y-X Euler angles (ρ, χ, η) [rad], FLU → ENU."""
    r, p, y = 0.5 * r, 0.5 * p, 0.5 * y
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@njit
def report_law(out: np.ndarray, o: np.ndarray, at: int) -> tuple:
    """A law kernel's ``out`` = (u (3), s (3), …): s into ``o[at:at + 3]``; returns u as 3 floats."""
    o[at], o[at + 1], o[at + 2] = out[3], out[4], out[5]
    return out[0], out[1], out[2]


@njit
def cascade_setpoint(ux: float, uy: float, uz: float, yaw_ref: float, p: np.ndarray, rp: np.ndarray,
                     eu: np.ndarray, X: np.ndarray, P: np.ndarray, L: np.ndarray, o: np.ndarray) -> tuple:
    """u_tr (ENU) [N] → (thrust_raw, thrust_sat [N], ρ_d, χ_d, η_d [rad]), eqs. 49–51, robust form.

    Then the command filter (state in ``X``) toward (ρ_d, χ_d, η_d); writes p_d, e_p, euler_d,
    euler_d_filt, e_eta and u_tr into ``o``. ``p``, ``rp`` measured and desired position [m],
    ``eu`` measured Euler angles [rad].
    """
    lim = seg(P, L, S_LIM)
    thrust_raw = math.sqrt(ux * ux + uy * uy + uz * uz)
    lx, ly, lz = tilt_limit(ux, uy, uz, lim[0], lim[1])
    u1, roll_d, pitch_d = thrust_attitude_from_force(lx, ly, lz, yaw_ref)
    thrust = lim[2] if u1 < lim[2] else (lim[3] if u1 > lim[3] else u1)
    yaw_d = wrap_pi(yaw_ref)
    u, cx, cc = seg(X, L, S_CF_U), seg(X, L, S_CF_X), seg(P, L, S_CF_C)
    u[0], u[1], u[2] = roll_d, pitch_d, yaw_d
    command_filter_step(cx, seg(X, L, S_CF_V), u, seg(P, L, S_CF_M), cc[0], cc[1], seg(P, L, S_CF_WRAP),
                        seg(X, L, S_CF_ACC))
    for i in range(3):
        o[O_PD + i] = rp[i]
        o[O_EP + i] = p[i] - rp[i]
        o[O_EUD + i] = u[i]
        o[O_EUF + i] = cx[i]
    o[O_EETA], o[O_EETA + 1], o[O_EETA + 2] = eu[0] - roll_d, eu[1] - pitch_d, wrap_pi(eu[2] - yaw_d)
    o[O_UTR], o[O_UTR + 1], o[O_UTR + 2] = ux, uy, uz
    return thrust_raw, thrust, roll_d, pitch_d, yaw_d


@njit
def cascade_torque(thrust_raw: float, thrust: float, tr: float, tp: float, ty: float, P: np.ndarray,
                   L: np.ndarray, o: np.ndarray) -> tuple:
    """Actuator mode: u_r [N·m] FLU saturated per axis; writes u_raw, u_sat (the command) into ``o``."""
    lim = seg(P, L, S_LIM)
    q0, q1, q2 = lim[4], lim[5], lim[6]
    sr = q0 if tr > q0 else (-q0 if tr < -q0 else tr)
    sp = q1 if tp > q1 else (-q1 if tp < -q1 else tp)
    sy = q2 if ty > q2 else (-q2 if ty < -q2 else ty)
    o[O_URAW], o[O_URAW + 1], o[O_URAW + 2], o[O_URAW + 3] = thrust_raw, tr, tp, ty
    o[O_USAT], o[O_USAT + 1], o[O_USAT + 2], o[O_USAT + 3] = thrust, sr, sp, sy
    return sr, sp, sy


@njit
def cascade_attitude_command(thrust_raw: float, thrust: float, roll_d: float, pitch_d: float, yaw_d: float,
                             X: np.ndarray, L: np.ndarray, o: np.ndarray) -> None:
    """Attitude mode: q_d of (ρ_d, χ_d, η_d), the filter's body-rate feed-forward [rad/s] FLU, and
    u_raw, u_sat = (thrust, 0, 0, 0), into ``o``."""
    cx, cv = seg(X, L, S_CF_X), seg(X, L, S_CF_V)
    ff = body_rates_from_euler_rates(cx[0], cx[1], cv[0], cv[1], cv[2])
    qd = quat_from_euler_zyx(roll_d, pitch_d, yaw_d)
    o[O_URAW], o[O_USAT] = thrust_raw, thrust
    for i in range(3):
        o[O_URAW + 1 + i] = 0.0
        o[O_USAT + 1 + i] = 0.0
        o[O_FF + i] = ff[i]
    for i in range(4):
        o[O_QD + i] = qd[i]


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

    Notes
    -----
    A subclass sets ``_LAW`` (``companion.control.step``), ``_KEYS_POS``/``_KEYS_ATT`` (the
    internals its laws report, in order) and calls ``_bind(x_owners, p_owners)`` with its law's
    arrays once they exist.
    """

    _LAW = -1
    _KEYS_POS: tuple[str, ...] = ("s1",)
    _KEYS_ATT: tuple[str, ...] = ("s2",)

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
        self._lim = np.array([limits.tilt_max, 0.05 * self.m0 * self.g,      # keep U_z > 0 (eq. 51)
                              limits.thrust_min, limits.thrust_max, *limits.torque_max], dtype=float)
        self._started = False
        from companion.control.step import cascade_step   # imports the law modules, which import this one
        self._step_kernel = cascade_step

    def _bind(self, x_owners: list, p_owners: list) -> None:
        """Pack the cascade's and the law's arrays into ``X``, ``P``, ``L`` (module doc)."""
        f = self.cmd_filter
        xo = [(f, "x"), (f, "v"), (f, "_acc"), (f, "_u")]
        po = [(f, "_m"), (f, "params"), (f, "_wrap"), (self, "_lim")]
        X, rx = pack_arrays(xo + x_owners)
        P, rp = pack_arrays(po + p_owners)
        self._X, self._P, self._L = X, P, layout(rx, rp, S_CF_M, N_SLOTS - S_CF_M)
        first = list(self._KEYS_POS) + ["p_d", "e_p", "euler_d", "euler_d_filt", "e_eta", "u_tr"]
        keys = first + (list(self._KEYS_ATT) if self.mode == "actuator" else []) + ["u_raw", "u_sat"]
        keys += [k for k in ("beta_hat1", "beta_hat2", "s1", "s2", "d_hat1", "d_hat2") if k not in keys]
        self._keys = {k: _KEYS[k] for k in keys}

    # --- hooks -------------------------------------------------------------------------
    def _reset_laws(self, state: State, eta_dot: tuple[float, float, float]) -> None:
        """Initialise the law's state from the first state (and while landed, ``_on_ground``)."""

    def _on_ground(self, state: State, eta_dot) -> None:
        """Called each step while ``state.landed``: hold integrators (PX4 resets them when landed)."""

    # --- contract ------------------------------------------------------------------------
    @staticmethod
    def _eta_dot(state: State) -> tuple[float, float, float]:
        eu, w = state.euler, state.omega
        return euler_rates_from_body_rates(float(eu[0]), float(eu[1]), float(w[0]), float(w[1]), float(w[2]))

    def reset(self, state: State) -> None:
        """Initialise filters and observers from the first state."""
        self.cmd_filter.reset(tuple(float(a) for a in state.euler))
        self._reset_laws(state, self._eta_dot(state))
        self._started = True

    def step(self, t: float, state: State, ref: Reference) -> StepResult:
        """One control step (see class doc); ``internals`` as listed in ``base.StepResult``."""
        if not self._started:
            self.reset(state)
        if state.landed:
            self._on_ground(state, self._eta_dot(state))
        o = np.zeros(N_OUT)
        act = self.mode == "actuator"
        self._step_kernel(self._LAW, act, state.p, state.v, state.q, state.omega, state.euler, ref.p, ref.v, ref.a,
                     ref.yaw, state.landed, self._X, self._P, self._L, o)
        if act:
            cmd = WrenchCommand(thrust=float(o[O_USAT]), torque=o[O_USAT + 1:O_USAT + 4])
        else:
            cmd = AttitudeCommand(q_d=o[O_QD:O_QD + 4], thrust=float(o[O_USAT]), rate_ff=o[O_FF:O_FF + 3])
        return StepResult(command=cmd, internals=Internals(o, self._keys))
