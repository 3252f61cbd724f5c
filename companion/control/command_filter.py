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

from mavlink_defs.jit import njit

__all__ = ["CommandFilter", "command_filter_step"]


@njit
def command_filter_step(x: np.ndarray, v: np.ndarray, u: np.ndarray, m: np.ndarray, w2: float, zw: float,
                        wrap: np.ndarray, acc: np.ndarray) -> None:
    """One exact-ZOH sample of x_c'' = ωn²(u − x_c) − 2ζωn x_c' per channel (module doc).

    ``x``, ``v`` (n,) filter value and rate, updated in place; ``u`` (n,) raw command; ``m`` (6,)
    the rows (x, v) of e^{A h} against (x, v, u); ``w2`` = ωn², ``zw`` = 2ζωn; ``wrap`` (n,) 1.0
    for angle channels (``u`` unwrapped to the state's branch); ``acc`` (n,) receives ẍ_c.
    """
    for i in range(x.shape[0]):
        ui = u[i]
        xi, vi = x[i], v[i]
        if wrap[i] != 0.0:
            ui = xi + (ui - xi + math.pi) % (2.0 * math.pi) - math.pi
        xn = m[0] * xi + m[1] * vi + m[2] * ui
        vn = m[3] * xi + m[4] * vi + m[5] * ui
        x[i], v[i] = xn, vn
        acc[i] = w2 * (ui - xn) - zw * vn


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
        self._m = np.array([Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[1, 0], Ad[1, 1], Ad[1, 2]], dtype=float)
        self._w2, self._2zw = wn * wn, 2.0 * zeta * wn
        self.params = np.array([self._w2, self._2zw])     # (ωn², 2ζωn) for a caller's kernel
        self.x = np.zeros(n)
        self.v = np.zeros(n)
        self.wrap = tuple(wrap) if wrap is not None else (False,) * n
        self._wrap = np.array([1.0 if w else 0.0 for w in self.wrap])
        self._u = np.zeros(n)
        self._acc = np.zeros(n)

    def reset(self, x0, v0=None) -> None:
        """Start at value ``x0`` (n,) and rate ``v0`` (zeros by default)."""
        self.x[:] = [float(a) for a in x0]
        self.v[:] = 0.0 if v0 is None else [float(a) for a in v0]

    def step(self, u) -> tuple[list[float], list[float], list[float]]:
        """Advance one sample toward the raw command ``u`` (n,); returns (x_c, ẋ_c, ẍ_c) lists.

        ẍ_c is the filter's acceleration at the new sample.
        """
        self._u[:] = u
        command_filter_step(self.x, self.v, self._u, self._m, self._w2, self._2zw, self._wrap, self._acc)
        return self.x.tolist(), self.v.tolist(), self._acc.tolist()
