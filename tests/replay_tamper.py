"""Copy a flight recording with one recorded companion setpoint changed (for the replay --check tests)."""

from __future__ import annotations

from pathlib import Path

from mavlink_defs.mav import mav
from mavlink_defs.recording.reader import read_metadata

SETPOINT_IDS = (mav.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET, mav.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)


def flown_stamps(path: str | Path) -> list[int]:
    """time_usec of every controller step of the flight (each answered by one recorded setpoint)."""
    from mavlink_defs.recording.reader import iter_json
    return [t_ns // 1000 for t_ns, _, _ in iter_json(path, "/companion/sample")]


def tamper(src: str | Path, dst: str | Path, time_usec: int, delta: float = 0.01) -> bool:
    """Write ``dst`` = ``src`` with the actuator setpoint stamped ``time_usec`` changed by ``delta``
    in its thrust control; True if such a setpoint was found."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    changed = False
    with open(src, "rb") as f, open(dst, "wb") as g:
        w = Writer(g)
        w.start()
        sids: dict = {}
        cids: dict = {}
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is not None and schema.id not in sids:
                sids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in cids:
                cids[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                      sids.get(channel.schema_id, 0), channel.metadata)
            data = message.data
            if channel.topic == "/mavlink/raw/companion.tx" and not changed:
                ms = mav.MAVLink(None).parse_buffer(bytearray(data)) or []
                if ms and ms[0].get_msgId() == SETPOINT_IDS[0] and int(ms[0].time_usec) == time_usec:
                    c = list(ms[0].controls)
                    c[3] += delta
                    m2 = mav.MAVLink_set_actuator_control_target_message(ms[0].time_usec, 0, 1, 1, c)
                    data = m2.pack(mav.MAVLink(None, srcSystem=1, srcComponent=191))
                    changed = True
            w.add_message(cids[channel.id], message.log_time, data, message.publish_time)
        for name, md in read_metadata(src).items():
            w.add_metadata(name, md)
        w.finish()
    return changed
