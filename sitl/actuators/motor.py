"""Brushless motor + propeller: throttle → steady-state speed (thrust-curve model), first-order
response with separate up/down time constants, speed limited by the battery (ω ≤ kv·V_loaded).

Steady state for throttle e (ESC input): stop (e < 0) → 0; below spin-min → linear up to idle;
above, x = (e − spin_min)/(1 − spin_min) and the thrust fraction (1 − f) x + f x² (f = the
physical thrust-curve factor) sets ω² = ω_idle² + (ω_max² − ω_idle²)((1 − f) x + f x²).
Dynamics: ω̇ = (ω_ss − ω)/τ, τ = τ_up when speeding up, τ_down when slowing, discretised exactly
for a held target: ω⁺ = ω + (1 − e^{−h/τ})(ω_ss − ω).
"""

from __future__ import annotations

import math

__all__ = ["MotorModel"]


class MotorModel:
    """Four identical motors.

    Parameters
    ----------
    omega_idle, omega_max : [rad/s]; tau_up, tau_down : [s]; kv : [rad/s/V]
    spin_min : float, ESC throttle of armed idle; thrust_curve : float f
    dt : float [s] step for the exact discretisation

    Attributes
    ----------
    omega : list of 4 float [rad/s]; target : list of 4 float [rad/s] steady-state targets;
    capped : bool, a target was limited by the battery voltage on the last step.
    """

    def __init__(self, *, omega_idle: float, omega_max: float, tau_up: float, tau_down: float,
                 kv: float, spin_min: float, thrust_curve: float, dt: float) -> None:
        self.omega_idle = float(omega_idle)
        self.omega_max = float(omega_max)
        self.kv = float(kv)
        self.spin_min = float(spin_min)
        self.fac = float(thrust_curve)
        self.a_up = 1.0 - math.exp(-dt / tau_up)
        self.a_down = 1.0 - math.exp(-dt / tau_down)
        self.omega = [0.0, 0.0, 0.0, 0.0]
        self.target = [0.0, 0.0, 0.0, 0.0]
        self.capped = False

    def speed_from_throttle(self, e: float) -> float:
        """Steady-state speed [rad/s] for ESC throttle e (−1: stop)."""
        if e < 0.0:
            return 0.0
        sm = self.spin_min
        wi = self.omega_idle
        if e < sm:
            return wi * e / sm
        x = (e - sm) / (1.0 - sm)
        f = self.fac
        tf = (1.0 - f) * x + f * x * x
        return math.sqrt(wi * wi + (self.omega_max * self.omega_max - wi * wi) * tf)

    def set_targets(self, e1: float, e2: float, e3: float, e4: float) -> None:
        """New ESC throttles (held until the next call)."""
        f = self.speed_from_throttle
        self.target = [f(e1), f(e2), f(e3), f(e4)]

    def step(self, voltage: float) -> list:
        """Advance one dt at pack voltage [V]; returns the rotor speeds [rad/s]."""
        cap = self.kv * voltage
        capped = False
        w = self.omega
        au, ad = self.a_up, self.a_down
        for i in range(4):
            tg = self.target[i]
            if tg > cap:
                tg = cap
                capped = True
            wi = w[i]
            wi += (au if tg > wi else ad) * (tg - wi)
            w[i] = wi if wi > 0.0 else 0.0
        self.capped = capped
        return w
