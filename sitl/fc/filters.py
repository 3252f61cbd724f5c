"""PX4's gyro filtering for the rate loop, in plain Python floats.

- ``LowPassFilter2p``: PX4 ``math::LowPassFilter2p`` (2nd-order Butterworth, bilinear transform,
  Direct Form II; ``src/lib/mathlib/math/filter/LowPassFilter2p.hpp``).
- ``AlphaFilter``: PX4 ``AlphaFilter`` first-order low-pass with α = dt / (dt + τ), τ = 1/(2π f_c)
  (``src/lib/mathlib/math/filter/AlphaFilter.hpp``).
- ``AngularVelocityFilter``: PX4 ``VehicleAngularVelocity`` per axis
  (``src/modules/sensors/vehicle_angular_velocity/VehicleAngularVelocity.cpp``): the rate fed to the
  rate loop is the gyro through the IMU_GYRO_CUTOFF 2-pole low-pass; the D-term input is the
  derivative of the *unfiltered* gyro through the IMU_DGYRO_CUTOFF first-order low-pass.
"""

from __future__ import annotations

import math

__all__ = ["AlphaFilter", "AngularVelocityFilter", "LowPassFilter2p"]


class LowPassFilter2p:
    """2nd-order Butterworth low-pass at ``cutoff_hz`` for samples at ``sample_hz``.

    Disabled (output = input) when cutoff ≤ 0 or ≥ sample/2, as PX4's ``set_cutoff_frequency``.
    """

    __slots__ = ("_a1", "_a2", "_b0", "_b1", "_b2", "_d1", "_d2", "enabled")

    def __init__(self, sample_hz: float, cutoff_hz: float) -> None:
        self._d1 = self._d2 = 0.0
        self.enabled = 0.0 < cutoff_hz < sample_hz / 2.0 and math.isfinite(sample_hz)
        if not self.enabled:
            self._b0, self._b1, self._b2, self._a1, self._a2 = 1.0, 0.0, 0.0, 0.0, 0.0
            return
        ohm = math.tan(math.pi * cutoff_hz / sample_hz)
        c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
        self._b0 = ohm * ohm / c
        self._b1 = 2.0 * self._b0
        self._b2 = self._b0
        self._a1 = 2.0 * (ohm * ohm - 1.0) / c
        self._a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c

    def apply(self, x: float) -> float:
        """Filter one sample (Direct Form II)."""
        if not self.enabled:
            return x
        d0 = x - self._d1 * self._a1 - self._d2 * self._a2
        y = d0 * self._b0 + self._d1 * self._b1 + self._d2 * self._b2
        self._d2, self._d1 = self._d1, d0
        return y

    def reset(self, x: float) -> float:
        """Set the state to the steady state of a constant input ``x``; returns ``x``."""
        if self.enabled:
            self._d1 = self._d2 = x / (1.0 + self._a1 + self._a2)
        return x


class AlphaFilter:
    """First-order low-pass y⁺ = y + α (x − y), α = dt / (dt + τ), τ = 1/(2π cutoff_hz); cutoff ≤ 0: pass-through."""

    __slots__ = ("_tau", "state")

    def __init__(self, cutoff_hz: float) -> None:
        self._tau = 1.0 / (2.0 * math.pi * cutoff_hz) if cutoff_hz > 0.0 else 0.0
        self.state = 0.0

    def update(self, x: float, dt: float) -> float:
        """Filter one sample ``x`` taken ``dt`` [s] after the previous one."""
        a = dt / (dt + self._tau) if dt + self._tau > 0.0 else 1.0
        self.state += a * (x - self.state)
        return self.state

    def reset(self, x: float = 0.0) -> None:
        self.state = float(x)


class AngularVelocityFilter:
    """Body rates FRD [rad/s] → (filtered rates [rad/s], filtered angular acceleration [rad/s²]).

    Parameters
    ----------
    sample_hz : float
        Gyro sample rate [Hz] (the rate loop's rate).
    gyro_cutoff_hz, dgyro_cutoff_hz : float
        IMU_GYRO_CUTOFF and IMU_DGYRO_CUTOFF [Hz].
    """

    __slots__ = ("_ld", "_lp", "_prev")

    def __init__(self, sample_hz: float, gyro_cutoff_hz: float, dgyro_cutoff_hz: float) -> None:
        self._lp = [LowPassFilter2p(sample_hz, gyro_cutoff_hz) for _ in range(3)]
        self._ld = [AlphaFilter(dgyro_cutoff_hz) for _ in range(3)]
        self._prev: list[float] | None = None

    def update(self, gyro, dt: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """One gyro sample ``gyro`` (3 floats, FRD) ``dt`` [s] after the last; the first sample resets."""
        g = [float(gyro[0]), float(gyro[1]), float(gyro[2])]
        if self._prev is None:
            self._prev = g
            return tuple(lp.reset(x) for lp, x in zip(self._lp, g)), (0.0, 0.0, 0.0)  # type: ignore[return-value]
        prev, inv = self._prev, (1.0 / dt if dt > 0.0 else 0.0)
        acc = tuple(self._ld[i].update((g[i] - prev[i]) * inv, dt) for i in range(3))
        self._prev = g
        return tuple(self._lp[i].apply(g[i]) for i in range(3)), acc  # type: ignore[return-value]
