"""The project's MAVLink module and connections that use it.

``mav`` is the generated binding (``mavlink_defs.generated.project``); ``connect`` opens a
pymavlink connection string (``udpin:``, ``udpout:``, ``udp:``, ``tcp:``, serial…) that packs
and parses with this dialect, MAVLink 2 only.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
# mavutil loads a default dialect at import (ardupilotmega, ~0.3 s); ours replaces it anyway.
os.environ.setdefault("MAVLINK_DIALECT", "minimal")

from pymavlink import mavutil  # noqa: E402

from mavlink_defs.generated import project as mav  # noqa: E402

__all__ = ["mav", "connect", "MemoryConn"]

import socket  # noqa: E402
import threading  # noqa: E402

UDP_RCVBUF = 1 << 21      # bytes asked for each UDP link's receive buffer (capped by net.core.rmem_max)
_PAIRS: dict[str, list] = {}
_PAIRS_LOCK = threading.Lock()


class MemoryConn:
    """One end of an in-process datagram link (``mem:NAME:a`` / ``mem:NAME:b``).

    A ``socketpair(AF_UNIX, SOCK_DGRAM)``: no network, datagram boundaries kept, a file
    descriptor for select(); the same ``recv``/``write``/``fd``/``close`` surface the link code
    uses on pymavlink's UDP connections, so both sides run unchanged in one process.
    """

    def __init__(self, sock: socket.socket, name: str) -> None:
        self.port = sock
        self.fd = sock.fileno()
        self.name = name
        sock.setblocking(False)

    def recv(self, n: int | None = None) -> bytes:
        try:
            return self.port.recv(65535)
        except (BlockingIOError, InterruptedError):
            return b""

    def write(self, buf) -> None:
        try:
            self.port.send(bytes(buf))
        except (BlockingIOError, ConnectionRefusedError, BrokenPipeError):
            pass      # peer gone or full: a lossy link, as UDP would be

    def close(self) -> None:
        self.port.close()


def _memory_end(url: str) -> MemoryConn:
    parts = url.split(":")
    if len(parts) != 3 or parts[2] not in ("a", "b") or not parts[1]:
        raise ValueError(f"memory link URL must be mem:NAME:a or mem:NAME:b, got {url!r}")
    with _PAIRS_LOCK:
        pair = _PAIRS.get(parts[1])
        if pair is None:
            a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
            for sk in (a, b):
                sk.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
                sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            pair = _PAIRS[parts[1]] = [a, b, 0]
        pair[2] += 1
        sock = pair[0] if parts[2] == "a" else pair[1]
        if pair[2] == 2:
            del _PAIRS[parts[1]]
    return MemoryConn(sock, url)


def connect(url: str, *, source_system: int, source_component: int, **kwargs):
    """Open ``url`` (a pymavlink connection string, or ``mem:NAME:a|b`` for an in-process link)
    speaking the project dialect.

    Returns the ``mavutil.mavfile`` (or a ``MemoryConn``); its ``.mav`` packs with the project
    dialect and ``source_system``/``source_component`` as the sender ids.
    """
    if url.startswith("mem:"):
        conn = _memory_end(url)
        conn.mav = mav.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
        conn.mav.robust_parsing = True
        return conn
    mavutil.mavlink = mav  # the dialect mavfile objects are built with
    mavutil.current_dialect = "project"
    conn = mavutil.mavlink_connection(url, source_system=source_system,
                                      source_component=source_component, **kwargs)
    conn.mav = mav.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    sk = getattr(conn, "port", None)
    if isinstance(sk, socket.socket) and sk.type == socket.SOCK_DGRAM:
        try:   # room for bursts (a flood, a descheduled process): the kernel drops what does not fit
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF)
        except OSError:
            pass
    return conn
