"""Time units: float seconds inside, integer µs/ms on the wire, integer ns in MCAP."""

from __future__ import annotations

__all__ = ["us_from_s", "s_from_us", "ms_from_s", "s_from_ms", "ns_from_s", "s_from_ns"]


def us_from_s(t: float) -> int:
    """Seconds → integer microseconds (rounded to nearest)."""
    return int(round(t * 1e6))


def s_from_us(t_us: int) -> float:
    """Integer microseconds → seconds."""
    return t_us * 1e-6


def ms_from_s(t: float) -> int:
    """Seconds → integer milliseconds (rounded to nearest)."""
    return int(round(t * 1e3))


def s_from_ms(t_ms: int) -> float:
    """Integer milliseconds → seconds."""
    return t_ms * 1e-3


def ns_from_s(t: float) -> int:
    """Seconds → integer nanoseconds (rounded to nearest)."""
    return int(round(t * 1e9))


def s_from_ns(t_ns: int) -> float:
    """Integer nanoseconds → seconds."""
    return t_ns * 1e-9
