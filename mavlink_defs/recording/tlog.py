"""Export raw MAVLink channels of a recording to a ``.tlog`` (what MAVProxy/QGC/mavlogdump read).

A tlog is a byte stream of records ``[8-byte big-endian µs timestamp][frame bytes]``. The
frames are byte copies of the recording's ``/mavlink/raw/<direction>`` channels. Timestamps are
UTC wall-clock µs since 1970, as MAVProxy writes them: the flight's UTC start (the
``wall_clock`` metadata of ``companion fly``, or ``sitl_clock`` of a ``sitl --record`` file)
plus the log time. In lockstep the sim runs faster than the wall clock, so only the start is
the true wall time; the spacing is sim time. A recording without either record starts at 0.

Dialect
-------
The frames use the project dialect, ``mavlink_defs/dialect/project.xml`` (upstream
``common.xml`` at the revision PX4 pins). Stock pymavlink tools decode with the dialect they
are given; pymavlink releases up to at least 2.4.50 ship a ``common.xml`` without ESC_STATUS
(291) and print ``UNKNOWN_291``. Point them at ours (pymavlink generates the module on first
use, into its own ``dialects/v20``)::

    MAVLINK20=1 MDEF=/tmp/hgdo-flight-mdef mavlogdump.py --dialect project FILE.tlog

:func:`mdef_dir` creates that directory (``v1.0/project.xml`` and its includes, the layout
pymavlink's ``MDEF`` expects); ``companion export`` does, and prints the command.
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
from pathlib import Path
from typing import Iterable

from mavlink_defs.recording.reader import iter_raw, read_metadata
from mavlink_defs.timebase import NS_PER_US

__all__ = ["export_tlog", "utc_start_ns", "DIALECT_DIR", "mdef_dir"]

_TS = struct.Struct(">Q")
DIALECT_DIR = Path(__file__).resolve().parent.parent / "dialect"   # project.xml and its includes


def utc_start_ns(mcap_path: str | os.PathLike) -> int | None:
    """UTC [ns since 1970] at log time 0 of a recording, or None when it has no wall-clock record."""
    meta = read_metadata(mcap_path)
    for name in ("wall_clock", "companion/wall_clock", "sitl_clock", "sitl/sitl_clock"):
        v = meta.get(name, {}).get("utc_start_ns")
        if v:
            return int(v)
    return None


def export_tlog(mcap_path: str | os.PathLike, out_path: str | os.PathLike,
                directions: Iterable[str] | None = ("sitl.tx",), *, start_ns: int | None = None) -> int:
    """Write the raw frames of ``directions`` to ``out_path`` in log-time order.

    Parameters
    ----------
    mcap_path : path
        A finished recording.
    out_path : path
        The ``.tlog`` to create (overwritten).
    directions : iterable of str or None
        Raw directions to include (merged by time); None = every raw channel.
    start_ns : int, optional
        UTC [ns since 1970] of log time 0; default :func:`utc_start_ns` of the file (0 if none).

    Returns
    -------
    int
        Frames written. (A datagram recorded as one raw message may hold several frames;
        it is copied as-is.)
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    dirs = None if directions is None else list(directions)
    t0 = (utc_start_ns(mcap_path) or 0) if start_ns is None else int(start_ns)
    n = 0
    pack = _TS.pack
    with open(out, "wb") as f:
        for log_time_ns, _direction, frame in iter_raw(mcap_path, dirs):
            f.write(pack((t0 + max(0, log_time_ns)) // NS_PER_US))
            f.write(frame)
            n += 1
    return n


def mdef_dir() -> Path:
    """A directory laid out as pymavlink's ``MDEF`` (``v1.0/<dialect>.xml``) with the project dialect."""
    d = Path(tempfile.gettempdir()) / "hgdo-flight-mdef"
    v1 = d / "v1.0"
    v1.mkdir(parents=True, exist_ok=True)
    for xml in DIALECT_DIR.glob("*.xml"):
        shutil.copyfile(xml, v1 / xml.name)
    return d

