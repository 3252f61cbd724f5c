"""ESC output (FC side) and input decoding (ESC side): PWM 1000–2000 µs or DShot600.

FC side (PX4 output driver): thrust fraction u ∈ [0, 1] → THR_MDL_FAC linearisation
x = (−(1 − f) + √((1 − f)² + 4 f u)) / (2 f) (the inverse of the thrust curve
u = (1 − f) x + f x²) → throttle e = spin_min + (1 − spin_min) x → PWM
round(pwm_min + e (pwm_max − pwm_min)) µs (1 µs quantisation) or DShot 48 + round(1999 e)
(11 bits, 48..2047; 0 = motor stop). Disarmed: PWM pwm_min (motor stopped), DShot 0.
The FC latches a new output at ``rate_hz`` (zero-order hold between updates; done by the chain).

ESC side: output value → throttle e ∈ [0, 1], or −1 for "stop".
"""

from __future__ import annotations

import math

import numpy as np

from mavlink_defs.jit import njit

__all__ = ["EscOutput", "esc_throttle", "esc_encode", "esc_decode"]

DSHOT_MIN = 48
DSHOT_MAX = 2047


@njit
def esc_throttle(u: float, c: np.ndarray) -> float:
    """Thrust fraction u → throttle e (THR_MDL_FAC compensation, then spin-min offset; module doc).

    ``c`` = ``EscOutput.params``: (DShot 0/1, pwm_min [µs], pwm_max [µs], spin_min, THR_MDL_FAC).
    """
    f = c[4]
    if f > 1e-6:
        a = 1.0 - f
        x = (-a + math.sqrt(a * a + 4.0 * f * u)) / (2.0 * f)
    else:
        x = u
    return c[3] + (1.0 - c[3]) * x


@njit
def esc_encode(u: float, armed: bool, c: np.ndarray) -> int:
    """u ∈ [0, 1] → PWM [µs] or DShot value (``c`` as in ``esc_throttle``)."""
    if c[0] != 0.0:
        if not armed:
            return 0
        return DSHOT_MIN + int(round(1999.0 * esc_throttle(u, c)))
    if not armed:
        return int(c[1])
    return int(round(c[1] + esc_throttle(u, c) * (c[2] - c[1])))


@njit
def esc_decode(value: float, c: np.ndarray) -> float:
    """ESC side: command → throttle e ∈ [0, 1], −1.0 for motor stop (``c`` as in ``esc_throttle``)."""
    if c[0] != 0.0:
        if value < DSHOT_MIN:
            return -1.0
        x = (value - DSHOT_MIN) / 1999.0
    else:
        if value <= c[1]:
            return -1.0
        x = (value - c[1]) / (c[2] - c[1])
    return x if x < 1.0 else 1.0


class EscOutput:
    """Encode/decode ESC commands.

    Parameters
    ----------
    protocol : "pwm" | "dshot600"; pwm_min_us, pwm_max_us : int; spin_min : float (0..0.5)
    thrust_curve : float, PX4 THR_MDL_FAC (0 linear, 1 quadratic thrust vs throttle)
    """

    DSHOT_MIN = DSHOT_MIN
    DSHOT_MAX = DSHOT_MAX

    def __init__(self, *, protocol: str, pwm_min_us: int, pwm_max_us: int, spin_min: float,
                 thrust_curve: float) -> None:
        self.dshot = protocol == "dshot600"
        self.pwm_min = int(pwm_min_us)
        self.pwm_max = int(pwm_max_us)
        self.spin_min = float(spin_min)
        self.fac = float(thrust_curve)
        self.params = np.array([1.0 if self.dshot else 0.0, self.pwm_min, self.pwm_max, self.spin_min, self.fac])

    def throttle_from_u(self, u: float) -> float:
        """Thrust fraction u → throttle e (THR_MDL_FAC compensation, then spin-min offset)."""
        return esc_throttle(float(u), self.params)

    def encode(self, u: float, armed: bool) -> int:
        """u ∈ [0, 1] → PWM [µs] or DShot value."""
        return int(esc_encode(float(u), bool(armed), self.params))

    def decode(self, value: int) -> float:
        """ESC side: command → throttle e ∈ [0, 1], −1.0 for motor stop."""
        return esc_decode(float(value), self.params)

    def pwm_equivalent(self, value: int) -> int:
        """SERVO_OUTPUT_RAW value [µs]: the PWM itself, or DShot mapped onto 1000–2000."""
        if not self.dshot:
            return value
        if value < self.DSHOT_MIN:
            return 1000
        return 1000 + int(round(1000.0 * (value - self.DSHOT_MIN) / 1999.0))
