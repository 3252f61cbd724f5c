"""Second-order command filter: desired attitude → its rates and accelerations (DESIGN §6).

x_c'' = ωn² (x − x_c) − 2 ζ ωn x_c' per channel, exactly discretised (zero-order hold of the
raw command over a sample), so it is stable for any ωn·h. Outputs (x_c, ẋ_c, ẍ_c), used as the
desired Euler angles p_d, ṗ_d, p̈_d of the attitude law (eqs. 29–34). Symbols: ``wn`` ωn
[rad/s], ``zeta`` ζ.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

__all__ = ["CommandFilter"]


class CommandFilter:
    """Second-order low-pass command filter for ``n`` channels.

    Parameters
    ----------
    wn : float
        Natural frequency ωn [rad/s].
    zeta : float
        Damping ratio ζ.
    h : float
        Sample time [s].
    n : int
        Channels (3: roll, pitch, yaw).
    wrap : tuple of bool or None
        Channels that are angles: the input is unwrapped to the filter state's branch.
    """

    def __init__(self, wn: float, zeta: float, h: float, n: int = 3,
                 wrap: tuple[bool, ...] | None = None) -> None:
        if wn <= 0.0 or zeta <= 0.0 or h <= 0.0:
            raise ValueError(f"bad command filter wn={wn}, zeta={zeta}, h={h}")
        self.wn, self.zeta, self.h, self.n = float(wn), float(zeta), float(h), int(n)
        A = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
        Ad = expm(A * h)
        # x⁺ = Ad[0,0] x + Ad[0,1] v + Ad[0,2] u ; v⁺ likewise
        self._m = tuple(float(v) for v in (Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[1, 0], Ad[1, 1], Ad[1, 2]))
        self._w2, self._2zw = wn * wn, 2.0 * zeta * wn
        self.x = [0.0] * n
        self.v = [0.0] * n
        self.wrap = tuple(wrap) if wrap is not None else (False,) * n

    def reset(self, x0, v0=None) -> None:
        """Start at value ``x0`` (n,) and rate ``v0`` (zeros by default)."""
        self.x = [float(a) for a in x0]
        self.v = [0.0] * self.n if v0 is None else [float(a) for a in v0]

    def step(self, u) -> tuple[list[float], list[float], list[float]]:
        """Advance one sample toward the raw command ``u`` (n,); returns (x_c, ẋ_c, ẍ_c) lists.

        ẍ_c is the filter's acceleration at the new sample.
        """
        m00, m01, m02, m10, m11, m12 = self._m
        w2, zw = self._w2, self._2zw
        xs, vs = self.x, self.v
        acc = [0.0] * self.n
        for i in range(self.n):
            ui = u[i]
            x, v = xs[i], vs[i]
            if self.wrap[i]:
                ui = x + (ui - x + math.pi) % (2.0 * math.pi) - math.pi
            xn = m00 * x + m01 * v + m02 * ui
            vn = m10 * x + m11 * v + m12 * ui
            xs[i], vs[i] = xn, vn
            acc[i] = w2 * (ui - xn) - zw * vn
        return list(xs), list(vs), acc
