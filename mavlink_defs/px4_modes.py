"""PX4 flight modes as MAVLink's custom_mode encodes them.

``custom_mode = main_mode << 16 | sub_mode << 24`` (PX4 ``px4_custom_mode.h``).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["MainMode", "AutoSubMode", "custom_mode", "modes_from_custom", "mode_name",
           "MODE_BY_NAME"]


class MainMode(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


def custom_mode(main: int, sub: int = 0) -> int:
    """PX4 custom_mode word of (main, sub)."""
    return (int(main) << 16) | (int(sub) << 24)


def modes_from_custom(cm: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode word."""
    return (cm >> 16) & 0xFF, (cm >> 24) & 0xFF


_NAMES = {
    (MainMode.MANUAL, 0): "MANUAL", (MainMode.ALTCTL, 0): "ALTCTL",
    (MainMode.POSCTL, 0): "POSCTL", (MainMode.ACRO, 0): "ACRO",
    (MainMode.OFFBOARD, 0): "OFFBOARD", (MainMode.STABILIZED, 0): "STABILIZED",
    (MainMode.AUTO, AutoSubMode.READY): "AUTO.READY",
    (MainMode.AUTO, AutoSubMode.TAKEOFF): "AUTO.TAKEOFF",
    (MainMode.AUTO, AutoSubMode.LOITER): "AUTO.LOITER",
    (MainMode.AUTO, AutoSubMode.MISSION): "AUTO.MISSION",
    (MainMode.AUTO, AutoSubMode.RTL): "AUTO.RTL",
    (MainMode.AUTO, AutoSubMode.LAND): "AUTO.LAND",
}
MODE_BY_NAME = {name: (int(m), int(s)) for (m, s), name in _NAMES.items()}


def mode_name(main: int, sub: int = 0) -> str:
    """PX4's name of a (main, sub) mode, e.g. 'AUTO.LAND'; 'UNKNOWN(m,s)' otherwise."""
    key = (main, sub if main == MainMode.AUTO else 0)
    return _NAMES.get(key, f"UNKNOWN({main},{sub})")  # type: ignore[arg-type]
