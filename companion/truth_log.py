"""The SITL's truth kept on disk in chunks: ``TruthSeries.at`` for flights of any length (glue).

``TruthLog`` holds the rows ``companion.truth.truth_row`` makes of each ``/sitl/truth`` record
(t_us, p, v ENU, q FLU→ENU, q̇: 15 float64, 120 bytes at 50 Hz) in a ``ChunkFile`` (one chunk in
memory, the rest in an anonymous temporary file), plus the first time of each chunk. ``at``
interpolates exactly as ``TruthSeries.at`` does (same rows, same code: ``TruthSeries._at`` on the
few rows a batch of query times needs), so the values are the same bit for bit
(``tests/companion/test_truth_log.py``). Records must come in time order (a recording read in
log-time order, a runner's tap); one that does not falls back to a ``TruthSeries`` in memory.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from companion.chunk_file import ChunkFile
from companion.truth import AT_CHUNK, TRUTH_TOPIC, TruthSeries, check_covered, truth_row

__all__ = ["TruthLog", "read_truth_log", "truth_log_from_records"]

TRUTH_CHUNK_ROWS = 4096      # truth rows per chunk: 480 KB, 82 s at 50 Hz
_NCOL = 15                   # t_us (int64 bits), p 3, v 3, q 4, q_dot 4


class TruthLog:
    """True state samples on disk; ``at`` as ``TruthSeries.at``."""

    def __init__(self, chunk_rows: int | None = None, dir: str | None = None) -> None:
        self._f = ChunkFile(_NCOL, TRUTH_CHUNK_ROWS if chunk_rows is None else chunk_rows, dir)
        self._firsts: list[int] = []      # t_us of each chunk's first row [µs]
        self._last = None
        self._sorted = True
        self._whole: TruthSeries | None = None   # the fallback for records out of order

    def __len__(self) -> int:
        return len(self._f)

    def add(self, t_ns: int, d: dict) -> None:
        """One ``/sitl/truth`` record (log time [ns], NED/FRD dict)."""
        t_us, p, v, q, qd = truth_row(t_ns, d)
        if self._last is not None and t_us < self._last:
            self._sorted = False
        if len(self._f) % self._f.chunk_rows == 0:
            self._firsts.append(int(t_us))
        self._last = t_us
        row = self._f.next_row()
        row[0] = np.array(t_us, dtype=np.int64).view(np.float64)
        row[1:4], row[4:7], row[7:11], row[11:15] = p, v, q, qd

    def _rows(self, a: int, b: int) -> TruthSeries:
        """Rows a..b (inclusive) as a ``TruthSeries`` of their own."""
        c = self._f.chunk_rows
        blk = np.concatenate([self._f.read(k) for k in range(a // c, b // c + 1)], axis=1)
        blk = blk[:, a - (a // c) * c:b - (a // c) * c + 1]
        return TruthSeries(t_us=blk[0].view(np.int64), p=np.ascontiguousarray(blk[1:4].T),
                           v=np.ascontiguousarray(blk[4:7].T), q=np.ascontiguousarray(blk[7:11].T),
                           q_dot=np.ascontiguousarray(blk[11:15].T))

    def _count_le(self, t_us: int) -> int:
        """How many rows have t ≤ ``t_us`` (``searchsorted(side="right")`` over every row)."""
        k = bisect_right(self._firsts, t_us) - 1
        if k < 0:
            return 0
        ts = self._f.read(k, 0, 1)[0].view(np.int64)
        return k * self._f.chunk_rows + int(np.searchsorted(ts, t_us, side="right"))

    def whole(self) -> TruthSeries:
        """Every row at once, sorted by time (memory: the whole channel)."""
        if self._whole is None:
            n = len(self)
            s = self._rows(0, n - 1) if n else TruthSeries(*(np.empty((0, w)) for w in (1, 3, 3, 4, 4)))
            order = np.argsort(s.t_us.reshape(-1).astype(np.int64), kind="stable")
            self._whole = TruthSeries(t_us=s.t_us.reshape(-1).astype(np.int64)[order], p=s.p[order],
                                      v=s.v[order], q=s.q[order], q_dot=s.q_dot[order])
        return self._whole

    def at(self, t_us: ArrayLike) -> tuple[NDArray, NDArray]:
        """``TruthSeries.at``: (position (m, 3) ENU [m], Euler (m, 3) [rad]) at FC times ``t_us``
        [µs], reading for each ``AT_CHUNK`` of them only the rows they fall between."""
        if not self._sorted:
            return self.whole().at(t_us)
        tq = np.asarray(t_us, dtype=np.int64)
        n = len(self)
        check_covered(n, self._firsts[0] if n else 0, self._last if n else 0, tq)
        p = np.empty((tq.size, 3))
        eu = np.empty((tq.size, 3))
        for lo in range(0, tq.size, AT_CHUNK):
            q = tq[lo:lo + AT_CHUNK]
            # the rows TruthSeries.at uses for these times: i and i + 1, i = (rows ≤ t) − 1 clipped
            # to [0, n − 2]; from the first time's i to the row after the last time's i, so the
            # index into these rows is clipped only where the global one is (at the last sample)
            a = min(max(self._count_le(int(q.min())) - 1, 0), n - 2)
            b = min(self._count_le(int(q.max())), n - 1)
            p[lo:lo + AT_CHUNK], eu[lo:lo + AT_CHUNK] = self._rows(a, b)._at(q)
        return p, eu

    def close(self) -> None:
        self._f.close()


def truth_log_from_records(records: Iterable[tuple[int, dict]]) -> TruthLog:
    """A ``TruthLog`` of ``(log_time_ns, /sitl/truth dict)`` pairs."""
    log = TruthLog()
    for t_ns, d in records:
        log.add(t_ns, d)
    return log


def read_truth_log(path: str | Path) -> TruthLog | None:
    """The truth channel of a recording, streamed into a ``TruthLog``; None when it has none."""
    from mavlink_defs.recording.reader import iter_json
    log = truth_log_from_records((t_ns, d) for t_ns, topic, d in iter_json(path, TRUTH_TOPIC)
                                 if topic == TRUTH_TOPIC)
    if not len(log):
        log.close()
        return None
    return log
