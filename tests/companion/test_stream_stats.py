"""Chunked statistics equal numpy's on the whole array, bit for bit (companion.stream_stats)."""

import numpy as np
import pytest

from companion.metrics import axis_stats
from companion.stream_stats import AxisAccumulator, PairwiseSum, kth_smallest, median, percentile


def _values(n: int, seed: int) -> np.ndarray:
    """Values over six decades with both signs: any change of summation order shows in the last bits."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n) * 10 ** rng.uniform(-3, 3, n)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 1000, 4096, 4097, 8200, 100_003])
@pytest.mark.parametrize("piece", [1, 13, 4096, 1 << 20])
def test_pairwise_sum_in_pieces_is_np_sum(n, piece):
    if n > 10_000 and piece < 13:
        pytest.skip("slow and adds nothing: 13-value pieces already split every node")
    x = _values(n, n)
    s = PairwiseSum(n)
    for lo in range(0, n, piece):
        s.feed(x[lo:lo + piece])
    assert s.total() == np.sum(x)


def test_pairwise_sum_differs_from_a_naive_running_sum():
    # GIVEN values whose running sum rounds differently: the check above would catch a plain loop
    x = _values(100_003, 1)
    assert float(np.sum(x)) != sum(float(v) for v in x)


def test_pairwise_sum_refuses_a_wrong_count():
    s = PairwiseSum(3)
    s.feed(np.ones(2))
    with pytest.raises(ValueError):
        s.total()
    with pytest.raises(ValueError):
        s.feed(np.ones(2))


@pytest.mark.parametrize("n", [1, 2, 129, 50_001])
def test_axis_accumulator_is_axis_stats(n):
    e = _values(n, 3)
    acc = AxisAccumulator(n)
    for lo in range(0, n, 4099):
        acc.feed(e[lo:lo + 4099])
    assert acc.stats() == axis_stats(e)
    assert np.isnan(AxisAccumulator(0).stats().rmse)


@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 5000, 40_001])
@pytest.mark.parametrize("kind", ["spread", "ties", "near"])
def test_order_statistics_are_numpys(n, kind):
    x = _values(n, n + 7)
    if kind == "ties":
        x = np.round(x, 0)
    elif kind == "near":                 # step periods: equal but for the last bits of the mantissa
        x = np.diff(np.arange(n + 1) * 0.002)
    chunks = lambda: (x[lo:lo + 777] for lo in range(0, n, 777))   # noqa: E731
    srt = np.sort(x)
    for k in {0, n // 2, n - 1}:
        assert kth_smallest(chunks, k, limit=16, bits=4) == srt[k]      # tiny limits: many passes
    assert median(chunks, n) == float(np.median(x))
    for q in (0.0, 1.0, 50.0, 99.0, 99.9, 100.0):
        assert percentile(chunks, n, q) == float(np.percentile(x, q)), q
