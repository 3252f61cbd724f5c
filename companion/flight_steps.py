"""Per-step columns for the post-flight metrics, kept on disk in chunks (glue over ``chunk_file``).

A controller step's ``Sample`` (state, reference, command, internals dict) costs ~4 KB; the
metrics need 22 numbers of it. ``StepLog`` keeps those numbers as one 23-value float64 row per
step (184 bytes: 166 MB for a 30 min flight at 500 Hz) in a ``ChunkFile``: the rows of the
current chunk (``chunk_rows``, 16384 by default: 3 MB) in memory, the full chunks in an
anonymous temporary file (no name: nothing is left behind, whatever ends the flight). So the
companion's memory does not grow with the flight's length. The metrics read the rows back a
chunk at a time (``chunks``, ``companion.flight_stream``); ``series`` loads them whole, as the
``StepSeries`` that ``series_from_samples`` builds from the samples, value for value (for a
caller that wants the arrays: ``companion report`` and the tests). The samples go to the
recording as they are made.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from companion.chunk_file import ChunkFile
from companion.control_loop import command_vector
from companion.flight_metrics import StepSeries, raw_attitude, tracked_attitude
from mavlink_defs.timebase import us_from_s

__all__ = ["StepLog", "FIELDS", "CHUNK_ROWS"]

CHUNK_ROWS = 16384     # rows per chunk (3 MB); read when a log is made, so a test may make it tiny

# column layout: t, t_us (int64 bits), phase code, step wall time [s], p_d 3, p_est 3, euler_est 3, euler_cmd 3,
# euler_raw 3, u 4
_T, _TUS, _PH, _DT, _PD, _PE, _EE, _EC, _ER, _U, _NCOL = 0, 1, 2, 3, 4, 7, 10, 13, 16, 19, 23
# field → (first column, width); "phase" is the phase's code (``StepLog.phase_names``), "step_s" the
# controller's wall time [s]; the rest are the StepSeries fields of the same name
FIELDS = {"t": (_T, 1), "t_us": (_TUS, 1), "phase": (_PH, 1), "step_s": (_DT, 1), "p_d": (_PD, 3),
          "p_est": (_PE, 3), "euler_est": (_EE, 3), "euler_cmd": (_EC, 3), "euler_raw": (_ER, 3), "u": (_U, 4)}
_SERIES_FLOATS = ("t", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u")


def _field(block: np.ndarray, name: str) -> np.ndarray:
    """A field's values from its (width, m) columns: (m,) or a C-contiguous (m, width) array."""
    if name == "t_us":
        return block[0].view(np.int64)
    if name == "phase":
        return block[0].astype(np.int64)
    return block[0] if len(block) == 1 else np.ascontiguousarray(block.T)


class StepLog:
    """The metrics columns of every controller step of one flight.

    ``chunk_rows``: rows per chunk (the memory the log holds: 184 bytes a row); ``dir``: the
    directory of its anonymous file (the system's temporary directory by default)."""

    def __init__(self, mode: str, chunk_rows: int | None = None, dir: str | None = None) -> None:
        self.mode = mode
        self._f = ChunkFile(_NCOL, CHUNK_ROWS if chunk_rows is None else chunk_rows, dir)
        self._phases: dict[str, int] = {}
        self.last = None                 # the last Sample (progress line)

    def __len__(self) -> int:
        return len(self._f)

    @property
    def chunk_rows(self) -> int:
        return self._f.chunk_rows

    @property
    def error(self) -> str | None:
        """Why the rows could not go to disk (they were kept in memory), else None."""
        return self._f.error

    def add(self, smp, step_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Keep one ``Sample`` (and its controller time ``step_s`` [s]); returns the tracked
        attitude command [rad] and command vector it computed (the recording uses them)."""
        euler_cmd = tracked_attitude(self.mode, smp.command, smp.internals)
        u = command_vector(smp.command)
        row = self._f.next_row()
        row[_T] = smp.t
        row[_TUS] = np.array(us_from_s(smp.state.t), dtype=np.int64).view(np.float64)
        row[_PH] = self._phases.setdefault(smp.phase, len(self._phases))
        row[_DT] = step_s
        row[_PD:_PD + 3] = smp.ref.p
        row[_PE:_PE + 3] = smp.state.p
        row[_EE:_EE + 3] = smp.state.euler
        row[_EC:_EC + 3] = euler_cmd
        row[_ER:_ER + 3] = raw_attitude(smp.internals, smp.ref.yaw)
        row[_U:_U + 4] = u
        self.last = smp
        return euler_cmd, u

    @property
    def nbytes(self) -> int:
        """Bytes of the rows written so far (on disk, bar the current chunk) [B]."""
        return len(self) * 8 * _NCOL

    @property
    def resident_bytes(self) -> int:
        """Bytes of rows the log holds in memory: one chunk (more only after a write error) [B]."""
        return 8 * _NCOL * (self.chunk_rows + self.chunk_rows * len(self._f._kept))

    def phase_names(self) -> list[str]:
        """The phase names by code (the order they first came in)."""
        return sorted(self._phases, key=self._phases.get)

    def phase_code(self, name: str) -> int | None:
        """The code of phase ``name`` in the ``phase`` field, None if no step had it."""
        return self._phases.get(name)

    def chunks(self, fields: tuple[str, ...]) -> Iterator[dict[str, np.ndarray]]:
        """Every chunk's ``fields`` (names of ``FIELDS``), in step order, as arrays of their own:
        (m,) for one-wide fields (``t_us`` int64, ``phase`` int64 codes), else (m, width)."""
        for k in range(self._f.n_chunks):
            yield {name: _field(self._f.read(k, FIELDS[name][0], FIELDS[name][0] + FIELDS[name][1]), name)
                   for name in fields}

    def step_times(self) -> Iterator[np.ndarray]:
        """Controller step wall times [s], a chunk at a time."""
        return (c["step_s"] for c in self.chunks(("step_s",)))

    def series(self) -> StepSeries:
        """Every step's columns at once, as ``series_from_samples`` gives them (memory: the whole log)."""
        parts = list(self.chunks(_SERIES_FLOATS + ("t_us", "phase")))

        def cat(name):
            return np.concatenate([p[name] for p in parts]) if parts else np.empty((0, FIELDS[name][1])).squeeze()
        names = np.array(self.phase_names() or [""])
        out = {name: cat(name) for name in _SERIES_FLOATS}
        out["t"] = out["t"].reshape(-1)
        t_us = cat("t_us").astype(np.int64).reshape(-1)
        phase = names[cat("phase").astype(np.int64).reshape(-1)]
        return StepSeries(t_us=t_us, phase=phase, **out)

    def close(self) -> None:
        """Free the rows (the file has no name: closing it is all there is to remove)."""
        self._f.close()
