"""Fractional-order operators of the sliding surfaces, paper eq. (29).

s = v e + D^(λ−1) e + ė with 0 < λ < 1, so D^(λ−1) is a Riemann–Liouville fractional *integral*
of order α = 1 − λ (DESIGN §6). Symbols: ``lam`` λ, ``alpha`` α = 1 − λ, ``h`` sample time [s],
``wb``/``wh`` the approximation band [rad/s], ``order`` N (2N + 1 pole–zero pairs).

Real-time form: Oustaloup's recursive approximation (A. Oustaloup, F. Levron, B. Mathieu,
F. Nanot, 2000, "Frequency-band complex noninteger differentiator: characterization and
synthesis", IEEE TCAS-I 47(1)) of s^(−α) on [wb, wh], in partial fractions, each first-order
term Tustin-discretised. D^λ e = d/dt D^(λ−1) e is the backward difference of that same
filtered signal, so s and ṡ agree (DESIGN §6).

Reference: full-memory Grünwald–Letnikov sums (``grunwald_letnikov``), O(n²), for tests only.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavlink_defs.jit import njit

__all__ = ["FractionalIntegral", "oustaloup_zpk", "grunwald_letnikov", "fractional_step"]


@njit
def fractional_step(x: np.ndarray, ys: np.ndarray, mem: np.ndarray, af: np.ndarray, bf: np.ndarray,
                    K: float, alp: float, ih: float, integ: np.ndarray, deriv: np.ndarray) -> None:
    """One sample of D^(λ−1) x and D^λ x for n channels (eq. 29, Oustaloup + Tustin, class doc).

    ``x`` (n,) input; ``ys`` (n, M) first-order term states; ``mem`` (3n + 1,) = previous input
    (n), previous D^(λ−1) (n), low-pass state (n), then 1.0 until the first sample after a reset;
    ``af``, ``bf`` (M,) Tustin coefficients; ``K`` the direct gain; ``alp`` the output low-pass
    pole (0: none); ``ih`` = 1/h [1/s]. Writes ``integ`` = D^(λ−1) x and ``deriv`` = D^λ x (n,);
    updates ``ys`` and ``mem`` in place.
    """
    n = x.shape[0]
    for c in range(n):
        xc = x[c]
        u = xc + mem[c]
        mem[c] = xc
        acc = K * xc
        for k in range(af.shape[0]):
            v = af[k] * ys[c, k] + bf[k] * u          # Tustin of r_k/(s + p_k)
            ys[c, k] = v
            acc += v
        if alp != 0.0:
            acc = alp * mem[2 * n + c] + (1.0 - alp) * acc
            mem[2 * n + c] = acc
        integ[c] = acc
    first = mem[3 * n] != 0.0
    mem[3 * n] = 0.0
    for c in range(n):
        # no derivative kick at switch-on: D^λ starts at 0
        deriv[c] = 0.0 if first else (integ[c] - mem[n + c]) * ih
        mem[n + c] = integ[c]


def oustaloup_zpk(gamma: float, wb: float, wh: float, order: int
                  ) -> tuple[NDArray, NDArray, float]:
    """Oustaloup approximation of s^γ on [wb, wh] [rad/s]: H(s) = K ∏ (s + z_k)/(s + p_k).

    Parameters
    ----------
    gamma : float
        Order γ (negative: integral), |γ| < 1.
    wb, wh : float
        Band edges [rad/s], 0 < wb < wh.
    order : int
        N; 2N + 1 zero/pole pairs, k = −N..N.

    Returns
    -------
    z, p : ndarray
        (2N+1,) zero and pole corner frequencies [rad/s] (the roots are −z, −p).
    K : float
        Gain wh^γ.
    """
    k = np.arange(-order, order + 1, dtype=float)
    m = 2 * order + 1
    ratio = wh / wb
    z = wb * ratio ** ((k + order + 0.5 * (1.0 - gamma)) / m)
    p = wb * ratio ** ((k + order + 0.5 * (1.0 + gamma)) / m)
    return z, p, wh ** gamma


class FractionalIntegral:
    """Recursive D^(λ−1) = I^α (α = 1 − λ) and D^λ for ``n`` channels, eq. (29).

    Parameters
    ----------
    lam : float
        λ in (0, 1).
    h : float
        Sample time [s].
    n : int
        Number of channels (3 for a position or attitude error vector).
    wb, wh : float
        Approximation band [rad/s]; wh is capped at 0.3·π/h so Tustin's frequency warping stays
        below about 3 % in the band.
    order : int
        Oustaloup order N (2N + 1 first-order terms).
    w_lp : float or None
        Optional first-order low-pass [rad/s] on the output (exactly discretised). The Oustaloup
        form has a constant high-frequency gain K = wh^(−α), so its derivative D^λ differentiates
        measurement noise like K·s; the low-pass bounds that gain at K·w_lp (noisy sensors).

    Notes
    -----
    Eq. 29: D^(λ−1) with 0 < λ < 1 is a fractional integral (DESIGN §6). The approximation has
    finite DC gain wb^(−α) (the true integral's is infinite), which keeps the term bounded under
    a persistent error, like an integrator with a leak below wb. Measured against Grünwald–
    Letnikov (tests/companion/test_fractional.py): relative RMS error ≤ 3 % on steps, ramps and sines up
    to 5 rad/s, ≤ 4 % at 20 rad/s, over 10 s with the default band [1e-3, 300] rad/s and N = 4 at h = 2 ms.
    """

    def __init__(self, lam: float, h: float, n: int = 3, wb: float = 1e-3, wh: float = 300.0,
                 order: int = 4, w_lp: float | None = None) -> None:
        if not (0.0 < lam < 1.0):
            raise ValueError(f"lam must be in (0, 1), got {lam}")
        if not (h > 0.0 and 0.0 < wb < wh and order >= 1 and n >= 1):
            raise ValueError(f"bad FractionalIntegral arguments h={h}, wb={wb}, wh={wh}, order={order}")
        self.lam = float(lam)
        self.alpha = 1.0 - self.lam
        self.h = float(h)
        self.n = int(n)
        self.wh = min(float(wh), 0.3 * math.pi / h)
        self.wb = float(wb)
        z, p, K = oustaloup_zpk(-self.alpha, self.wb, self.wh, order)
        # partial fractions: H(s) = K + Σ r_k / (s + p_k)
        r = np.empty_like(p)
        for i, pk in enumerate(p):
            num = K * np.prod(z - pk)
            den = np.prod(np.delete(p, i) - pk)
            r[i] = num / den
        c = 2.0 / h
        # Tustin of r/(s+p): y[n] = −a1 y[n−1] + b0 (x[n] + x[n−1])
        self._a = (-(p - c) / (c + p)).reshape(-1, 1)
        self._b = (r / (c + p)).reshape(-1, 1)
        self._K = float(K)
        self.af = np.ascontiguousarray(self._a.ravel())
        self.bf = np.ascontiguousarray(self._b.ravel())
        self._af = self.af.tolist()
        self._alp = math.exp(-w_lp * h) if w_lp else 0.0
        self.reset()
        self.z, self.p, self.r = z, p, r

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Zero memory: the integral starts at t = 0 (RL lower terminal); ``x0`` is ignored.

        In place once allocated: a controller's step kernel may hold views of ``ys`` and ``mem``.
        """
        if not hasattr(self, "ys"):
            self.ys = np.zeros((self.n, len(self._af)))
            self.mem = np.zeros(3 * self.n + 1)
            self._integ = np.zeros(self.n)
            self._deriv = np.zeros(self.n)
        self.ys[:] = 0.0
        self.mem[:] = 0.0
        self.mem[3 * self.n] = 1.0

    def step_f(self, x) -> tuple[list[float], list[float]]:
        """``step`` on a float sequence (n,) → (D^(λ−1) x, D^λ x) as lists."""
        self.step_into(np.asarray(x, dtype=np.float64), self._integ, self._deriv)
        return self._integ.tolist(), self._deriv.tolist()

    def step_into(self, x: NDArray, integ: NDArray, deriv: NDArray) -> None:
        """``step`` writing D^(λ−1) x and D^λ x into ``integ``, ``deriv`` (n,) (``fractional_step``)."""
        fractional_step(x, self.ys, self.mem, self.af, self.bf, self._K, self._alp, 1.0 / self.h, integ, deriv)

    def step(self, x: ArrayLike) -> tuple[NDArray, NDArray]:
        """Advance one sample with input ``x`` (n,); returns (D^(λ−1) x, D^λ x), each (n,).

        The first step after ``reset`` treats the signal as switched on at t = 0 (x = 0 before)
        and returns D^λ = 0 (no derivative kick).
        """
        i, d = np.zeros(self.n), np.zeros(self.n)
        self.step_into(np.asarray(x, dtype=np.float64).ravel(), i, d)
        return i, d


def grunwald_letnikov(x: ArrayLike, q: float, h: float) -> NDArray:
    """Full-memory Grünwald–Letnikov D^q x on a uniform grid (q < 0: integral of order −q).

    Parameters
    ----------
    x : array_like
        (n,) samples x(k h), k = 0..n−1, with x = 0 for t < 0.
    q : float
        Order.
    h : float
        Sample time [s].

    Returns
    -------
    ndarray
        (n,) D^q x at each sample: h^(−q) Σ_j w_j x_{k−j}, w_0 = 1, w_j = w_{j−1}(1 − (q + 1)/j).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    w = np.empty(n)
    w[0] = 1.0
    for j in range(1, n):
        w[j] = w[j - 1] * (1.0 - (q + 1.0) / j)
    return h ** (-q) * np.convolve(x, w)[:n]
