"""harness.paired: paired bootstrap intervals (seeded, per-draw differences) and the spread stats."""

from __future__ import annotations

import numpy as np
import pytest

from harness.paired import bootstrap_median, improvement_pct, paired_diff, spread_stats


def test_interval_brackets_the_median_and_is_reproducible():
    x = np.random.default_rng(3).normal(2.0, 1.0, 200)
    a, b = bootstrap_median(x), bootstrap_median(x)
    assert a == b                                           # seeded: same input, same interval
    lo, hi = a["ci95"]
    assert lo < a["median"] < hi and a["n"] == 200
    assert 1.6 < lo and hi < 2.4                           # median of N(2, 1), n = 200: ±0.2 or so


def test_paired_difference_uses_the_draws_not_the_spread():
    # large spread across draws, constant +1 offset within each pair: the paired CI is exactly [1, 1]
    ref = np.random.default_rng(1).uniform(0.0, 100.0, 50)
    d = paired_diff(ref + 1.0, ref)
    assert d["median"] == pytest.approx(1.0) and d["ci95"] == pytest.approx([1.0, 1.0])
    z = paired_diff(ref, ref)
    assert z["median"] == 0.0 and z["ci95"] == [0.0, 0.0]


def test_improvement_sign_and_value():
    base = np.array([0.10, 0.20, 0.40, 0.08])
    imp = improvement_pct(0.75 * base, base)                # ours 25 % better on every draw
    assert imp["median"] == pytest.approx(25.0) and imp["ci95"] == pytest.approx([25.0, 25.0])
    worse = improvement_pct(1.5 * base, base)
    assert worse["median"] == pytest.approx(-50.0)


def test_bad_input():
    with pytest.raises(ValueError):
        paired_diff([1.0, 2.0], [1.0])
    e = bootstrap_median([float("nan")])
    assert e["median"] is None and e["n"] == 0
    s = spread_stats([0.1, 0.2, 0.3, float("nan")])
    assert s["median"] == pytest.approx(0.2) and s["worst"] == pytest.approx(0.3) and s["n"] == 3
