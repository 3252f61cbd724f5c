"""Statistics over data that arrives in chunks, bit for bit what numpy gives on the whole array (pure).

- ``PairwiseSum(n)``: ``np.sum`` of n values fed in pieces. numpy sums a contiguous float64
  array pairwise: n ≤ 128 in one 8-way unrolled block, else the first ``n2 = n//2 − (n//2) % 8``
  values and the rest, each the same way, added. The split depends only on a node's size, so
  a node of ≤ ``block`` values summed by ``np.sum`` alone is exactly that node's sum in the
  whole array's tree; the nodes above are added here in numpy's order.
- ``AxisAccumulator(n)``: ``metrics.axis_stats`` (mae, rmse, max, mean) of n error values.
- ``kth_smallest``: exact order statistics over a re-iterable stream of chunks, in a few passes
  of radix refinement on the values' sortable bit patterns (memory: one histogram and at most
  ``limit`` values), and ``median`` / ``percentile`` from them as ``np.median`` and
  ``np.percentile`` (method "linear") compute them.

No value may be NaN for the order statistics (numpy sorts NaN last; these keys do not).
``tests/companion/test_stream_stats.py`` checks each against numpy on the whole array.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from companion.metrics import AxisStats

__all__ = ["PairwiseSum", "AxisAccumulator", "kth_smallest", "median", "percentile"]

PW_BLOCK = 4096        # values per directly summed node (≥ numpy's 128-value blocks; any size gives the same sum)


def _tree(n: int, block: int):
    """numpy's pairwise split of n values: an int (a node summed whole) or (left, right)."""
    if n <= block:
        return n
    n2 = n // 2
    n2 -= n2 % 8
    return (_tree(n2, block), _tree(n - n2, block))


def _leaves(node) -> list[int]:
    return [node] if isinstance(node, int) else _leaves(node[0]) + _leaves(node[1])


class PairwiseSum:
    """``np.sum`` of exactly ``n`` float64 values fed in order, in any pieces (``feed``)."""

    def __init__(self, n: int, block: int = PW_BLOCK) -> None:
        self.n = n
        self._tree = _tree(n, block)
        self._sizes = _leaves(self._tree)
        self._vals: list[np.float64] = []
        self._buf = np.empty(max(self._sizes))
        self._fill = 0
        self._fed = 0

    def feed(self, x: np.ndarray) -> None:
        """The next values (1-D)."""
        x = np.ascontiguousarray(x, dtype=np.float64).ravel()
        self._fed += x.size
        if self._fed > self.n:
            raise ValueError(f"PairwiseSum: fed {self._fed} values, expected {self.n}")
        pos = 0
        while pos < x.size:
            size = self._sizes[len(self._vals)]
            take = x[pos:pos + size - self._fill]
            pos += take.size
            if self._fill == 0 and take.size == size:
                self._vals.append(np.sum(take))        # a whole node of the tree, summed by numpy
                continue
            self._buf[self._fill:self._fill + take.size] = take
            self._fill += take.size
            if self._fill == size:
                self._vals.append(np.sum(self._buf[:size]))
                self._fill = 0

    def total(self) -> np.float64:
        """The sum (``np.sum`` of the n values); raises unless exactly n were fed."""
        if self._fed != self.n:
            raise ValueError(f"PairwiseSum: fed {self._fed} values, expected {self.n}")
        if self.n == 0:
            return np.sum(np.empty(0))
        it = iter(self._vals)

        def ev(node):
            return next(it) if isinstance(node, int) else ev(node[0]) + ev(node[1])
        return ev(self._tree)


class AxisAccumulator:
    """``metrics.axis_stats`` of n error values fed in order (NaN statistics when n = 0)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self._abs, self._sq, self._sum = PairwiseSum(n), PairwiseSum(n), PairwiseSum(n)
        self._max: list[np.float64] = []

    def feed(self, e: np.ndarray) -> None:
        if e.size == 0:
            return
        a = np.abs(e)
        self._abs.feed(a)
        self._sq.feed(e * e)
        self._sum.feed(e)
        self._max.append(np.max(a))

    def stats(self) -> AxisStats:
        if self.n == 0:
            nan = float("nan")
            return AxisStats(nan, nan, nan, nan)
        n = self.n
        return AxisStats(mae=float(self._abs.total() / n), rmse=float(np.sqrt(self._sq.total() / n)),
                         max=float(np.max(np.array(self._max))), mean=float(self._sum.total() / n))


def _keys(x: np.ndarray) -> np.ndarray:
    """uint64 keys that sort as the float64 values ``x`` do (NaN excepted)."""
    b = np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)
    return np.where(b >> np.uint64(63), ~b, b | np.uint64(1 << 63))


def _histogram(chunks: Iterable[np.ndarray], lo: int, shift: int, bits: int) -> tuple[np.ndarray, int]:
    """Counts of the keys in [lo, lo + 2^(shift+bits)) by bins of 2^shift, and the keys below lo."""
    counts = np.zeros(1 << bits, dtype=np.int64)
    below = 0
    lo_u = np.uint64(lo)
    for x in chunks:
        k = _keys(x)
        ge = k >= lo_u
        below += int(np.count_nonzero(~ge))
        rel = (k[ge] - lo_u) >> np.uint64(shift)
        rel = rel[rel < (1 << bits)]
        counts += np.bincount(rel.astype(np.int64), minlength=1 << bits)
    return counts, below


def kth_smallest(chunks: Callable[[], Iterable[np.ndarray]], k: int, limit: int = 1 << 16,
                 bits: int = 16) -> float:
    """The value of rank ``k`` (0-based, as ``np.partition`` puts it) of every value the chunks
    ``chunks()`` yield (called once per pass; memory: 2^bits counts and ≤ ``limit`` values)."""
    lo, width_bits = 0, 64
    while True:
        shift = max(width_bits - bits, 0)
        counts, below = _histogram(chunks(), lo, shift, width_bits - shift)
        cum = np.cumsum(counts)
        b = int(np.searchsorted(cum, k - below, side="right"))
        if b >= len(cum):
            raise ValueError(f"rank {k} of {below + int(cum[-1])} values")
        before = below + (int(cum[b - 1]) if b else 0)
        lo += b << shift
        width_bits = shift
        if counts[b] <= limit or shift == 0:
            break
    lo_u, hi = np.uint64(lo), lo + (1 << width_bits)
    vals = []
    for x in chunks():
        kk = _keys(x)
        sel = kk >= lo_u
        if hi < (1 << 64):
            sel &= kk < np.uint64(hi)
        vals.append(np.asarray(x, dtype=np.float64)[sel])
    return float(np.sort(np.concatenate(vals))[k - before])


def median(chunks: Callable[[], Iterable[np.ndarray]], n: int) -> float:
    """``float(np.median(values))`` of the n values the chunks yield (n ≥ 1)."""
    ranks = [n // 2 - 1, n // 2] if n % 2 == 0 else [n // 2]
    return float(np.mean(np.array([kth_smallest(chunks, r) for r in ranks]), axis=0))


def percentile(chunks: Callable[[], Iterable[np.ndarray]], n: int, q: float) -> float:
    """``float(np.percentile(values, q))`` (method "linear") of the n values the chunks yield (n ≥ 1)."""
    vi = (n - 1) * np.true_divide(q, 100)                     # numpy's virtual index
    prev = n - 1 if vi >= n - 1 else int(np.floor(vi))
    nxt = prev if vi >= n - 1 else prev + 1
    gamma = vi - (-1 if vi >= n - 1 else prev)                 # numpy marks the top as index −1
    a = np.float64(kth_smallest(chunks, prev))
    b = a if nxt == prev else np.float64(kth_smallest(chunks, nxt))
    diff = np.subtract(b, a)                                   # numpy's _lerp, at a scalar
    out = np.add(a, diff * gamma)
    if gamma >= 0.5:
        out = np.subtract(b, diff * (1 - gamma))
    return float(out)
