"""Synthetic MAVLink traffic for tests and benchmarks (no sockets).

:func:`random_message` fills any dialect message with random values of the right types and
ranges (optionally NaN/±Inf floats); :func:`flight_like_frames` yields a PX4-like telemetry
mix. Randomness comes in as a :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from mavlink_defs.mav import mav
from mavlink_defs.recording.schema import field_specs
from mavlink_defs.timebase import ns_from_s

__all__ = ["random_message", "all_message_classes", "flight_like_frames", "link"]

_INT_BOUNDS = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}
_PRINTABLE = np.array([ord(c) for c in "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_ "],
                      dtype=np.uint8)


def all_message_classes() -> list[type]:
    """Every message class of the dialect, by message id."""
    return [mav.mavlink_map[k] for k in sorted(mav.mavlink_map)]


def link(sysid: int = 1, compid: int = 1) -> "mav.MAVLink":
    """A MAVLink packer/parser with no file behind it (``pack``/``parse_char`` only)."""
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    m.robust_parsing = True
    return m


def _rand_int(rng: np.random.Generator, mav_type: str, extreme: bool) -> int:
    lo, hi = _INT_BOUNDS.get(mav_type, _INT_BOUNDS["uint8_t"])
    if extreme and rng.random() < 0.3:
        return int(lo if rng.random() < 0.5 else hi)
    return int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if lo == 0 else np.int64))


def _rand_float(rng: np.random.Generator, nan_fraction: float) -> float:
    u = rng.random()
    if u < nan_fraction:
        return math.nan
    if u < nan_fraction * 1.2:
        return math.inf if rng.random() < 0.5 else -math.inf
    return float(rng.normal(0.0, 100.0))


def random_message(cls: type, rng: np.random.Generator, *, nan_fraction: float = 0.1,
                   extreme_ints: bool = True):
    """An instance of ``cls`` with random field values (not yet packed).

    Parameters
    ----------
    cls : type
        A generated ``MAVLink_<name>_message`` class.
    rng : numpy.random.Generator
        Source of randomness.
    nan_fraction : float
        Probability of NaN per float value (±Inf at a fifth of that).
    extreme_ints : bool
        Sometimes use the type's min/max.
    """
    args = []
    for spec in field_specs(cls):
        if spec.kind == "char":
            length = spec.array_length or 1
            k = int(rng.integers(0, length, endpoint=True))
            args.append(bytes(rng.choice(_PRINTABLE, size=k)))
        elif spec.kind == "float":
            if spec.array_length:
                args.append([_rand_float(rng, nan_fraction) for _ in range(spec.array_length)])
            else:
                args.append(_rand_float(rng, nan_fraction))
        else:
            if spec.array_length:
                args.append([_rand_int(rng, spec.mav_type, extreme_ints) for _ in range(spec.array_length)])
            else:
                args.append(_rand_int(rng, spec.mav_type, extreme_ints))
    return cls(*args)


def flight_like_frames(rng: np.random.Generator, duration_s: float, *, t0_ns: int = 0,
                       sysid: int = 1, compid: int = 1) -> Iterator[tuple[int, object, bytes]]:
    """A PX4-like SITL telemetry stream: ``(log_time_ns, message, frame_bytes)`` in time order.

    Rates [Hz]: HIGHRES_IMU 250, ATTITUDE_QUATERNION 250, LOCAL_POSITION_NED 100,
    ODOMETRY 100, ESC_STATUS 50, SERVO_OUTPUT_RAW 50, ATTITUDE 50, SYS_STATUS 2,
    BATTERY_STATUS 2, HEARTBEAT 1 (≈ 850 msgs/s). Values are random but typed correctly.
    """
    rates = {"HIGHRES_IMU": 250, "ATTITUDE_QUATERNION": 250, "LOCAL_POSITION_NED": 100,
             "ODOMETRY": 100, "ESC_STATUS": 50, "SERVO_OUTPUT_RAW": 50, "ATTITUDE": 50,
             "SYS_STATUS": 2, "BATTERY_STATUS": 2, "HEARTBEAT": 1}
    by_name = {c.msgname: c for c in mav.mavlink_map.values()}
    packer = link(sysid, compid)
    events = []
    for name, hz in rates.items():
        if name not in by_name:
            continue
        period = 1.0 / hz
        n = int(duration_s * hz)
        events.extend((k * period, name) for k in range(n))
    events.sort()
    for t, name in events:
        msg = random_message(by_name[name], rng, nan_fraction=0.02)
        frame = bytes(msg.pack(packer))
        yield t0_ns + ns_from_s(t), msg, frame
