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

__all__ = ["mav", "connect"]


def connect(url: str, *, source_system: int, source_component: int, **kwargs):
    """Open ``url`` (a pymavlink connection string) speaking the project dialect.

    Returns the ``mavutil.mavfile``; its ``.mav`` packs with the project dialect and
    ``source_system``/``source_component`` as the sender ids.
    """
    mavutil.mavlink = mav  # the dialect mavfile objects are built with
    mavutil.current_dialect = "project"
    conn = mavutil.mavlink_connection(url, source_system=source_system,
                                      source_component=source_component, **kwargs)
    conn.mav = mav.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    return conn
