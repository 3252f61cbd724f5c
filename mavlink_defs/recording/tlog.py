"""Export raw MAVLink channels of a recording to a ``.tlog`` (what MAVProxy/QGC/mavlogdump read).

A tlog is a byte stream of records ``[8-byte big-endian µs timestamp][frame bytes]``. The
frames are byte copies of the recording's ``/mavlink/raw/<direction>`` channels; the timestamp
is ``log_time_ns // 1000``.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Iterable

from mavlink_defs.recording.reader import iter_raw

__all__ = ["export_tlog"]

_TS = struct.Struct(">Q")


def export_tlog(mcap_path: str | os.PathLike, out_path: str | os.PathLike,
                directions: Iterable[str] | None = ("sitl.tx",)) -> int:
    """Write the raw frames of ``directions`` to ``out_path`` in log-time order.

    Parameters
    ----------
    mcap_path : path
        A finished recording.
    out_path : path
        The ``.tlog`` to create (overwritten).
    directions : iterable of str or None
        Raw directions to include (merged by time); None = every raw channel. The default
        ``("sitl.tx",)`` is what the flight controller sent: a ground-station-style log.

    Returns
    -------
    int
        Frames written. (A datagram recorded as one raw message may hold several frames;
        it is copied as-is.)
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    dirs = None if directions is None else list(directions)
    n = 0
    pack = _TS.pack
    with open(out, "wb") as f:
        for log_time_ns, _direction, frame in iter_raw(mcap_path, dirs):
            f.write(pack(max(0, log_time_ns) // 1000))
            f.write(frame)
            n += 1
    return n
