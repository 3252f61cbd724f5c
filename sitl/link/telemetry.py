"""Telemetry stream scheduler: which message is due when, per link (PX4 ``configure_stream``).

Rates are in Hz of FC (sim) time. ``set_interval`` implements MAV_CMD_SET_MESSAGE_INTERVAL
semantics: interval −1 disables, 0 restores the default, > 0 sets the interval in µs.

Order within a tick (:data:`SEND_FIRST`): the messages a client reads *with* the state go
first (HEARTBEAT: armed and mode; EXTENDED_SYS_STATE: landed state), then the state itself
(ODOMETRY), then every other stream. A lockstep client can start on the state before the rest
of the tick's telemetry arrives, and what it knows when it answers never depends on timing:
UDP keeps one socket's order, so whatever the state depends on is already in its buffer.
"""

from __future__ import annotations

from mavlink_defs.mav import mav
from mavlink_defs.timebase import US_PER_S

__all__ = ["ONBOARD_RATES_HZ", "NORMAL_RATES_HZ", "SEND_FIRST", "StreamScheduler"]

SEND_FIRST = (mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
              mav.MAVLINK_MSG_ID_ODOMETRY)      # in this order, before every other stream
_RANK = {mid: i for i, mid in enumerate(SEND_FIRST)}

# PX4 mavlink_main.cpp, MAVLINK_MODE_ONBOARD (the offboard/API link, port 14540).
ONBOARD_RATES_HZ: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_TIMESYNC: 10.0,
    mav.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    mav.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_ESC_STATUS: 10.0,
    mav.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 10.0,
}

# PX4 MAVLINK_MODE_NORMAL (the GCS link, port 14550).
NORMAL_RATES_HZ: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 15.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 1.0,
    mav.MAVLINK_MSG_ID_ALTITUDE: 1.0,
}

# Messages a client may ask for with SET_MESSAGE_INTERVAL (the ones we know how to build).
STREAMABLE = frozenset(ONBOARD_RATES_HZ) | {mav.MAVLINK_MSG_ID_GPS_RAW_INT}


class StreamScheduler:
    """Next-due times per message id, in µs of FC time (integers: no drift, deterministic)."""

    __slots__ = ("_default", "_interval_us", "_next_us")

    def __init__(self, default_rates_hz: dict[int, float]) -> None:
        self._default = {k: int(round(US_PER_S / v)) for k, v in default_rates_hz.items() if v > 0}
        self._interval_us: dict[int, int] = dict(self._default)
        self._next_us: dict[int, int] = {k: 0 for k in self._interval_us}
        self._reorder()

    def _reorder(self) -> None:
        """Keep ``_next_us`` (iterated by :meth:`due`) in :data:`SEND_FIRST` order, then the rest."""
        nxt = self._next_us
        self._next_us = dict(sorted(nxt.items(), key=lambda kv: _RANK.get(kv[0], len(_RANK))))

    def set_interval(self, msg_id: int, interval_us: float, now_us: int) -> bool:
        """SET_MESSAGE_INTERVAL: −1 off, 0 default, > 0 interval [µs]. False if not streamable."""
        if msg_id not in STREAMABLE:
            return False
        if interval_us < 0:
            self._interval_us.pop(msg_id, None)
            self._next_us.pop(msg_id, None)
            return True
        iv = self._default.get(msg_id, 0) if interval_us == 0 else int(round(interval_us))
        if iv <= 0:
            self._interval_us.pop(msg_id, None)
            self._next_us.pop(msg_id, None)
            return True
        self._interval_us[msg_id] = iv
        new = msg_id not in self._next_us
        self._next_us[msg_id] = now_us  # due at once, then on the new interval
        if new:
            self._reorder()
        return True

    def rebase(self, now_us: int) -> None:
        """Make every stream due at ``now_us`` (the clock base changed, e.g. lockstep engaged)."""
        for mid in self._next_us:
            self._next_us[mid] = now_us

    def interval_us(self, msg_id: int) -> int:
        """Current interval [µs]; −1 when the stream is off (MESSAGE_INTERVAL semantics)."""
        return self._interval_us.get(msg_id, -1)

    def due(self, now_us: int) -> list[int]:
        """Message ids due at ``now_us``, in send order (:data:`SEND_FIRST` first); advances
        their next-due times."""
        out = []
        nxt = self._next_us
        for mid, t_next in nxt.items():
            if now_us >= t_next:
                out.append(mid)
                iv = self._interval_us[mid]
                t_next += iv
                if t_next <= now_us:  # skipped (e.g. clock jumped): resynchronise, no burst
                    t_next = now_us + iv
                nxt[mid] = t_next
        return out
