"""Brushless motor + propeller: throttle → steady-state speed (thrust-curve model), first-order
response with separate up/down time constants, speed limited by the battery (ω ≤ kv·V_loaded).

Steady state for throttle e (ESC input): stop (e < 0) → 0; below spin-min → linear up to idle;
above, x = (e − spin_min)/(1 − spin_min) and the thrust fraction (1 − f) x + f x² (f = the
physical thrust-curve factor) sets ω² = ω_idle² + (ω_max² − ω_idle²)((1 − f) x + f x²).

Dynamics, discretised exactly for a target held over the step h:

- ``lag = "speed"``: ω̇ = (ω_ss − ω)/τ, τ = τ_up when speeding up, τ_down when slowing:
  ω(s) = ω_ss + d e^{−s/τ}, d = ω(0) − ω_ss.
- ``lag = "thrust"`` (PX4 SIH's ``_u += dt/T_TAU (u_sp − _u)``, on thrust): the same on ω².

``step`` also returns the *mean* of ω² (and of ω) over the step, which the rotor forces use
so that the body sees the impulse of the rotor transient exactly (issue 12 item 7; holding
the end-of-step speed made every thrust change arrive half a step early):
mean ω² = ω_ss² + 2 ω_ss d a₁ + d² a₂ with a₁ = (τ/h)(1 − e^{−h/τ}), a₂ = (τ/2h)(1 − e^{−2h/τ}).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from mavlink_defs.jit import njit

__all__ = ["MotorModel", "motor_step", "motor_speed"]


@njit
def motor_speed(e: float, c: np.ndarray) -> float:
    """Steady-state speed [rad/s] for ESC throttle e (−1: stop), module doc; ``c`` = (spin_min,
    ω_idle [rad/s], ω_max [rad/s], thrust-curve factor f)."""
    if e < 0.0:
        return 0.0
    sm, wi = c[0], c[1]
    if e < sm:
        return wi * e / sm
    x = (e - sm) / (1.0 - sm)
    f = c[3]
    tf = (1.0 - f) * x + f * x * x
    wm = c[2]
    return math.sqrt(wi * wi + (wm * wm - wi * wi) * tf)


@njit
def motor_step(voltage: float, target: np.ndarray, w: np.ndarray, wsq: np.ndarray, wm: np.ndarray,
               kv: np.ndarray, on_sq: np.ndarray, coef: np.ndarray) -> bool:
    """Advance n motors one step at pack ``voltage`` [V] (module doc); returns ``capped``.

    ``target`` (n,) steady speeds [rad/s]; ``w`` (n,) speeds, updated in place to the end of the
    step; ``wsq``, ``wm`` (n,) receive the step means of ω² and ω; ``kv`` (n,) [rad/s/V];
    ``on_sq`` (n,) 1.0 where the lag acts on ω² (thrust); ``coef`` (n, 6) = (1 − e^{−h/τ}, a₁, a₂)
    for τ_up then for τ_down.
    """
    capped = False
    for i in range(w.shape[0]):
        tg = target[i]
        cap = kv[i] * voltage
        if tg > cap:
            tg = cap
            capped = True
        w0 = w[i]
        if on_sq[i] != 0.0:                     # lag on ω² (thrust)
            s0, st = w0 * w0, tg * tg
            j = 0 if st > s0 else 3
            a, a1 = coef[i, j], coef[i, j + 1]
            d = s0 - st
            s1 = s0 - a * d
            wsq[i] = st + d * a1
            w[i] = math.sqrt(s1) if s1 > 0.0 else 0.0
            wm[i] = 0.5 * (w0 + w[i])          # only the gyroscopic term uses it
            continue
        j = 0 if tg > w0 else 3
        a, a1, a2 = coef[i, j], coef[i, j + 1], coef[i, j + 2]
        d = w0 - tg
        w1 = w0 - a * d
        w[i] = w1 if w1 > 0.0 else 0.0
        wm[i] = tg + d * a1
        wsq[i] = tg * tg + 2.0 * tg * d * a1 + d * d * a2
    return capped


class MotorModel:
    """n motors, each with its own parameters.

    Parameters
    ----------
    motors : sequence of ``mavlink_defs.vehicle.Motor`` (one per rotor)
    escs : sequence of ``mavlink_defs.vehicle.Esc`` (spin_min, thrust_curve per rotor)
    dt : float [s] step for the exact discretisation

    Attributes
    ----------
    omega : (n,) float64 [rad/s] at the end of the last step; target : (n,) float64 [rad/s];
    omega_sq_mean, omega_mean : (n,) float64, means over the last step [rad²/s², rad/s];
    capped : bool, a target was limited by the battery voltage on the last step.
    """

    def __init__(self, motors: Sequence, escs: Sequence, *, dt: float) -> None:
        n = len(motors)
        self.n = n
        self.omega_idle = [float(m.omega_idle) for m in motors]
        self.omega_max = [float(m.omega_max) for m in motors]
        self.kv = [float(m.kv_rad_per_volt) for m in motors]
        self.on_sq = [m.lag == "thrust" for m in motors]
        self.spin_min = [float(e.spin_min) for e in escs]
        self.fac = [float(e.thrust_curve) for e in escs]
        self._coef = np.array([(*self._coefs(m.tau_up_s, dt), *self._coefs(m.tau_down_s, dt)) for m in motors])
        self._kv = np.array(self.kv)
        self._on_sq = np.array([1.0 if q else 0.0 for q in self.on_sq])
        self._w = np.zeros(n)
        self._target = np.zeros(n)
        self.omega_sq_mean = np.zeros(n)
        self.omega_mean = np.zeros(n)
        self.speed_params = np.array([[self.spin_min[i], self.omega_idle[i], self.omega_max[i], self.fac[i]]
                                      for i in range(n)])                  # ``motor_speed`` rows
        self.flags = np.zeros(1)                                          # (capped,)

    @property
    def capped(self) -> bool:
        """A target was limited by the battery voltage on the last step."""
        return bool(self.flags[0])

    @property
    def omega(self) -> np.ndarray:
        """(n,) rotor speeds [rad/s] at the end of the last step (assignable from any sequence)."""
        return self._w

    @omega.setter
    def omega(self, value: Sequence[float]) -> None:
        self._w[:] = value

    @property
    def target(self) -> np.ndarray:
        """(n,) steady-state speed targets [rad/s] (assignable from any sequence)."""
        return self._target

    @target.setter
    def target(self, value: Sequence[float]) -> None:
        self._target[:] = value

    @staticmethod
    def _coefs(tau: float, h: float) -> tuple[float, float, float]:
        """(1 − e^{−h/τ}, a₁, a₂) of the module docstring."""
        e1 = math.exp(-h / tau)
        return 1.0 - e1, tau / h * (1.0 - e1), 0.5 * tau / h * (1.0 - e1 * e1)

    def speed_from_throttle(self, e: float, i: int = 0) -> float:
        """Steady-state speed [rad/s] of motor ``i`` for ESC throttle e (−1: stop)."""
        return motor_speed(float(e), self.speed_params[i])

    def set_targets(self, throttles: Sequence[float]) -> None:
        """New ESC throttles (n,), held until the next call."""
        f = self.speed_from_throttle
        self.target = [f(e, i) for i, e in enumerate(throttles)]

    def step(self, voltage: float) -> np.ndarray:
        """Advance one dt at pack voltage [V]; returns the end-of-step rotor speeds [rad/s] (n,)."""
        self.flags[0] = motor_step(voltage, self._target, self._w, self.omega_sq_mean, self.omega_mean,
                                   self._kv, self._on_sq, self._coef)
        return self._w
