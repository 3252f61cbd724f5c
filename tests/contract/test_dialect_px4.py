"""The dialect follows PX4's current message set, and keeps the legacy PX4 ≤ v1.13 actuator message.

``tests/data/px4_main_rx_sample.tlog`` holds, for each message id PX4 main 02e73e3b sent the
companion during one delivery flight on SIH (``../shared/px4-reference``), its first two frames
as received (tlog: 8-byte big-endian µs timestamp + frame). With the dialect of pymavlink 2.4.50,
ids 8, 380, 410, 411 and 436 were unknown (122 of that flight's 14054 frames).
"""

from __future__ import annotations

import struct
from pathlib import Path

from mavlink_defs.mav import mav

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "px4_main_rx_sample.tlog"
ONCE_UNKNOWN = {8: "LINK_NODE_STATUS", 380: "TIME_ESTIMATE_TO_TARGET", 410: "EVENT",
                411: "CURRENT_EVENT_SEQUENCE", 436: "CURRENT_MODE"}


def _frames(path: Path) -> list[bytes]:
    """MAVLink frames of a tlog (v1 0xFE / v2 0xFD, signed v2 frames carry 13 more bytes)."""
    buf, out, i = path.read_bytes(), [], 0
    while i < len(buf):
        i += 8                                        # timestamp
        stx, n = buf[i], buf[i + 1]
        size = 12 + n + (13 if buf[i + 2] & 1 else 0) if stx == 0xFD else 8 + n
        out.append(buf[i:i + size])
        i += size
    return out


def _msgid(frame: bytes) -> int:
    return frame[7] | frame[8] << 8 | frame[9] << 16 if frame[0] == 0xFD else frame[5]


def test_every_frame_px4_main_sends_decodes_with_a_checked_crc():
    frames = _frames(SAMPLE)
    assert len(frames) == 70 and {_msgid(f) for f in frames} >= set(ONCE_UNKNOWN)
    for f in frames:
        parser = mav.MAVLink(None)                    # strict: a CRC or length error raises
        msgs = parser.parse_buffer(f)
        assert msgs and len(msgs) == 1, f"id {_msgid(f)}: no message from {f.hex()}"
        m = msgs[0]
        assert not m.get_type().startswith(("UNKNOWN", "BAD_DATA")), f"id {_msgid(f)} decodes as {m.get_type()}"
        assert m.get_msgId() == _msgid(f)
    names = {mav.mavlink_map[i].msgname for i in ONCE_UNKNOWN}
    assert names == set(ONCE_UNKNOWN.values())


def test_set_actuator_control_target_stays_decodable():
    # the legacy PX4 ≤ v1.13 profile (msg 139): kept even if upstream common.xml drops it, with the
    # CRC_EXTRA and fields PX4 v1.13 used, so v1.13 clients and our companion still interoperate
    cls = mav.mavlink_map[mav.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET]
    assert cls.msgname == "SET_ACTUATOR_CONTROL_TARGET" and cls.crc_extra == 168
    assert cls.fieldnames == ["time_usec", "group_mlx", "target_system", "target_component", "controls"]
    m = mav.MAVLink_set_actuator_control_target_message(123, 0, 1, 1, [0.1, -0.2, 0.3, 0.5, 0, 0, 0, 0])
    out = mav.MAVLink(None, srcSystem=2, srcComponent=191).parse_buffer(m.pack(mav.MAVLink(None, 2, 191)))
    assert tuple(out[0].controls[:4]) == struct.unpack("<4f", struct.pack("<4f", 0.1, -0.2, 0.3, 0.5))
