"""Time units: float seconds inside, integer µs/ms on the wire, integer ns in MCAP.

The one place where a time unit is converted (issue 12, contracts named once). Prefer the
``x_from_y`` helpers; the scale factors below are for per-step code, where a call (~50 ns) counts,
and for float results (benchmark µs, intervals) that the integer helpers would round. The integer
factors keep integer arithmetic exact and give a float the same product or quotient as the float
literal did (``t * US_PER_S == t * 1e6`` for a float ``t``).
"""

from __future__ import annotations

__all__ = ["us_from_s", "s_from_us", "ms_from_s", "s_from_ms", "ns_from_s", "s_from_ns", "us_from_ms", "ms_from_us",
           "ns_from_us", "us_from_ns", "sec_nsec_from_ns", "US_PER_S", "MS_PER_S", "NS_PER_S", "US_PER_MS",
           "NS_PER_US", "NS_PER_MS", "S_PER_US", "S_PER_MS", "S_PER_NS", "TEN_US_PER_S"]

US_PER_S = 1_000_000           # µs in a second
MS_PER_S = 1000                # ms in a second
NS_PER_S = 1_000_000_000       # ns in a second
US_PER_MS = 1000               # µs in a millisecond
NS_PER_US = 1000               # ns in a microsecond
NS_PER_MS = 1_000_000          # ns in a millisecond
S_PER_US = 1e-6                # s in a microsecond
S_PER_MS = 1e-3                # s in a millisecond
S_PER_NS = 1e-9                # s in a nanosecond
TEN_US_PER_S = 100_000         # MAVLink signing timestamp units (10 µs) in a second


def us_from_s(t: float) -> int:
    """Seconds → integer microseconds (rounded to nearest)."""
    return int(round(t * US_PER_S))


def s_from_us(t_us: int) -> float:
    """Integer microseconds (or an array of them) → seconds."""
    return t_us * S_PER_US


def ms_from_s(t: float) -> int:
    """Seconds → integer milliseconds (rounded to nearest)."""
    return int(round(t * MS_PER_S))


def s_from_ms(t_ms: int) -> float:
    """Integer milliseconds → seconds."""
    return t_ms * S_PER_MS


def ns_from_s(t: float) -> int:
    """Seconds → integer nanoseconds (rounded to nearest)."""
    return int(round(t * NS_PER_S))


def s_from_ns(t_ns: int) -> float:
    """Integer nanoseconds (or an array of them) → seconds."""
    return t_ns * S_PER_NS


def us_from_ms(t_ms: int) -> int:
    """Integer milliseconds → integer microseconds (exact)."""
    return t_ms * US_PER_MS


def ms_from_us(t_us: int) -> int:
    """Integer microseconds → integer milliseconds, truncated as MAVLink's ``time_boot_ms`` is."""
    return t_us // US_PER_MS


def ns_from_us(t_us: int) -> int:
    """Integer microseconds → integer nanoseconds (exact)."""
    return t_us * NS_PER_US


def us_from_ns(t_ns: int) -> int:
    """Integer nanoseconds → integer microseconds (rounded to nearest)."""
    return round(t_ns / NS_PER_US)


def sec_nsec_from_ns(t_ns: int) -> tuple[int, int]:
    """Nanoseconds → whole seconds and the nanoseconds after them, ``0 ≤ nsec < 10⁹`` (Foxglove/ROS time)."""
    return divmod(int(t_ns), NS_PER_S)
