"""Reading MAVLink datagrams off a pymavlink connection, the same way on both sides.

``read_datagrams`` drains every pending datagram (non-blocking), hands each one byte-exact to
a recording tap, parses it with the project dialect and sorts out what is not a valid
message: a CRC failure, other bad data, an unknown message id or a parser exception are
counted by kind in ``rejected`` and never raise. Glue (reads a socket).
"""

from __future__ import annotations

import collections
from typing import Callable

__all__ = ["read_datagrams"]


def read_datagrams(conn, parser, rejected: collections.Counter, *, tap: Callable[[bytes], None] | None = None,
                   max_datagrams: int = 1 << 30) -> tuple[list, int]:
    """(valid messages in arrival order, datagrams read) from ``conn`` (a ``mavutil.mavfile``)."""
    out = []
    n = 0
    while n < max_datagrams:
        try:
            data = conn.recv()
        except OSError:           # e.g. ECONNREFUSED surfaced on a connected UDP socket
            rejected["socket_error"] += 1
            break
        if not data:
            break
        if isinstance(data, str):
            data = data.encode("latin-1")
        n += 1
        if tap is not None:
            tap(data)
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:         # pymavlink raises on some malformed input: never let it escape
            rejected["parse_error"] += 1
            parser.buf = bytearray()
            parser.buf_index = 0
            continue
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA":
                reason = getattr(m, "reason", "") or ""
                rejected["bad_crc" if "crc" in reason.lower() else "bad_data"] += 1
            elif t.startswith("UNKNOWN"):
                rejected["unknown_msgid"] += 1
            else:
                out.append(m)
    return out, n
