"""Reading MAVLink datagrams off a pymavlink connection, the same way on both sides.

``read_datagrams`` drains every pending datagram (non-blocking), hands each one byte-exact to
a recording tap, parses it with the project dialect and sorts out what is not a valid
message: a CRC failure, a wrong length, a bad or missing signature, other bad data, an unknown
message id or a parser exception are counted by kind in ``rejected`` and never raise. On a
datagram link (UDP, ``mem:``) every datagram is parsed on its own: a truncated frame in one
datagram never swallows the frame that starts the next one. Glue (reads a socket).
"""

from __future__ import annotations

import collections
import socket
from typing import Callable

__all__ = ["read_datagrams", "reject_kind"]


def reject_kind(reason: str) -> str:
    """Counter key for a pymavlink BAD_DATA ``reason`` (the parser's error text)."""
    r = (reason or "").lower()
    if "signature" in r:
        return "bad_signature"
    if "crc" in r:
        return "bad_crc"
    if "length" in r or "unpack" in r:
        return "bad_length"
    if "prefix" in r:
        return "bad_prefix"
    return "bad_data"


def _is_datagram(conn) -> bool:
    sk = getattr(conn, "port", None)
    return isinstance(sk, socket.socket) and sk.type == socket.SOCK_DGRAM


def read_datagrams(conn, parser, rejected: collections.Counter, *, tap: Callable[[bytes], None] | None = None,
                   max_datagrams: int = 1 << 30) -> tuple[list, int]:
    """(valid messages in arrival order, datagrams read) from ``conn`` (a ``mavutil.mavfile``)."""
    out = []
    n = 0
    datagram = _is_datagram(conn)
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
        if datagram and parser.buf_len():
            # a frame never spans datagrams: drop what a truncated frame left behind
            rejected["truncated"] += 1
            parser.buf = bytearray()
            parser.buf_index = 0
        sg = getattr(parser, "signing", None)
        if sg is not None and sg.secret_key is not None:
            sg.reject_kind = None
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
                kind = reject_kind(getattr(m, "reason", "") or "")
                if kind == "bad_signature":
                    sg = getattr(parser, "signing", None)     # mavlink_defs.signing decided why
                    kind = getattr(sg, "reject_kind", None) or kind
                rejected[kind] += 1
            elif t.startswith("UNKNOWN"):
                rejected["unknown_msgid"] += 1
            else:
                out.append(m)
    if datagram and parser.buf_len():
        rejected["truncated"] += 1
        parser.buf = bytearray()
        parser.buf_index = 0
    return out, n
