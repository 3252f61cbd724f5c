"""Time conversions (mavlink_defs.timebase): exact integer forms, rounding and truncation as documented."""

from __future__ import annotations

import numpy as np

from mavlink_defs import timebase as tb


def test_integer_conversions_are_exact_and_agree_with_the_float_route():
    rng = np.random.default_rng(12)
    for t_us in map(int, rng.integers(0, 10**10, 2000)):      # up to ~2.8 h of FC time
        assert tb.ns_from_us(t_us) == tb.ns_from_s(tb.s_from_us(t_us)) == t_us * 1000
        assert tb.us_from_ns(tb.ns_from_us(t_us)) == t_us
        assert tb.us_from_s(tb.s_from_us(t_us)) == t_us


def test_ms_from_us_truncates_like_time_boot_ms_and_us_from_ms_is_exact():
    assert tb.ms_from_us(1999) == 1 and tb.ms_from_us(2000) == 2 and tb.ms_from_us(0) == 0
    assert tb.us_from_ms(tb.ms_from_us(123_456)) == 123_000
    assert tb.us_from_ms(7) == 7000


def test_us_from_ns_rounds_to_nearest():
    assert tb.us_from_ns(1_499) == 1 and tb.us_from_ns(1_501) == 2
    assert tb.s_from_ms(250) == 0.25 and tb.ms_from_s(0.0255) == 26


def test_scale_factors_give_the_same_numbers_as_the_literals_they_replace():
    # the factors stand in for 1e6, 1e-6, … in per-step and benchmark code: same float, bit for bit
    rng = np.random.default_rng(5)
    for t in map(float, rng.uniform(0.0, 1e4, 2000)):
        assert t * tb.US_PER_S == t * 1e6 and t * tb.MS_PER_S == t * 1e3 and t * tb.NS_PER_S == t * 1e9
        assert tb.US_PER_S / (t + 1.0) == 1e6 / (t + 1.0) and t / tb.NS_PER_US == t / 1e3
    for t_us in map(int, rng.integers(0, 10**12, 2000)):
        assert t_us * tb.S_PER_US == t_us * 1e-6 == tb.s_from_us(t_us)
        assert t_us // tb.US_PER_MS == tb.ms_from_us(t_us) and t_us * tb.NS_PER_US == tb.ns_from_us(t_us)
        assert t_us * tb.NS_PER_US // tb.NS_PER_MS == tb.ms_from_us(t_us)
    assert tb.US_PER_S == tb.US_PER_MS * tb.MS_PER_S and tb.NS_PER_S == tb.NS_PER_US * tb.US_PER_S
    assert tb.TEN_US_PER_S * 10 == tb.US_PER_S


def test_sec_nsec_from_ns_splits_with_a_non_negative_remainder():
    assert tb.sec_nsec_from_ns(0) == (0, 0)
    assert tb.sec_nsec_from_ns(1_999_999_999) == (1, 999_999_999)
    assert tb.sec_nsec_from_ns(2_000_000_000) == (2, 0)
    assert tb.sec_nsec_from_ns(np.int64(3_000_000_001)) == (3, 1)
    sec, nsec = tb.sec_nsec_from_ns(10**18 + 7)
    assert sec * tb.NS_PER_S + nsec == 10**18 + 7 and type(sec) is int and type(nsec) is int
