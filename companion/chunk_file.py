"""Fixed-width float64 rows kept on disk in chunks, for per-step logs of any flight length (glue).

``ChunkFile`` holds one chunk of ``chunk_rows`` rows in memory (column-major: ``(ncol,
chunk_rows)``) and appends each full chunk to an anonymous temporary file (``O_TMPFILE`` where
the kernel has it, else created and unlinked at once): the file has no name, so nothing is left
behind in the temporary directory whatever ends the process (success, error, SIGTERM, SIGINT,
even SIGKILL), and its pages sit in the page cache, not in the process's resident memory. Chunk
``k`` lies at byte ``k · ncol · chunk_rows · 8``, column ``j`` of it ``j · chunk_rows · 8``
further on, so one field of one chunk is one read. The last, partial chunk stays in memory.

When the file cannot be written (a full disk, a file-size limit) the chunks from then on are
kept in memory instead and ``error`` says why: the flight and its metrics go on.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator

import numpy as np

__all__ = ["ChunkFile"]


class ChunkFile:
    """Rows of ``ncol`` float64 values, appended one at a time (``next_row``) or in blocks
    (``append``), read back a chunk at a time (``read``, ``chunks``).

    ``dir``: where the anonymous file lives (the system's temporary directory by default)."""

    def __init__(self, ncol: int, chunk_rows: int, dir: str | None = None) -> None:
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")
        self.ncol, self.chunk_rows = ncol, chunk_rows
        self._buf = np.empty((ncol, chunk_rows))
        self._fill = 0                     # rows in the in-memory chunk
        self._done = 0                     # full chunks stored (file or memory)
        self._kept: dict[int, np.ndarray] = {}   # full chunks the file could not take
        self.error: str | None = None
        self._f = tempfile.TemporaryFile(dir=dir)

    def __len__(self) -> int:
        return self._done * self.chunk_rows + self._fill

    @property
    def n_chunks(self) -> int:
        """Chunks holding rows (the last may be partial)."""
        return self._done + (self._fill > 0)

    def next_row(self) -> np.ndarray:
        """The (ncol,) slot of a new row (a view: write its values into it)."""
        if self._fill == self.chunk_rows:
            self._store()
        self._fill += 1
        return self._buf[:, self._fill - 1]

    def append(self, rows: np.ndarray) -> None:
        """Append the rows of a (m, ncol) block."""
        rows = np.asarray(rows, dtype=float).reshape(-1, self.ncol)
        lo = 0
        while lo < len(rows):
            if self._fill == self.chunk_rows:
                self._store()
            take = min(len(rows) - lo, self.chunk_rows - self._fill)
            self._buf[:, self._fill:self._fill + take] = rows[lo:lo + take].T
            self._fill += take
            lo += take

    def _store(self) -> None:
        """The full in-memory chunk to the file (or, when it cannot be written, to memory)."""
        if self.error is None:
            try:
                self._f.seek(self._done * self._buf.nbytes)
                self._f.write(self._buf.data)
                self._f.flush()
            except OSError as e:
                self.error = f"the step log could not be written to disk ({e.strerror or e}); kept in memory"
        if self.error is not None:
            self._kept[self._done] = self._buf.copy()
        self._done += 1
        self._fill = 0

    def read(self, k: int, c0: int = 0, c1: int | None = None) -> np.ndarray:
        """Columns ``c0:c1`` of chunk ``k``: a (c1 − c0, rows) array of its own."""
        c1 = self.ncol if c1 is None else c1
        if k == self._done:
            return self._buf[c0:c1, :self._fill].copy()
        if k in self._kept:
            return self._kept[k][c0:c1].copy()
        if not 0 <= k < self._done:
            raise IndexError(f"chunk {k} of {self.n_chunks}")
        n = self.chunk_rows
        out = np.empty((c1 - c0, n))
        got = os.preadv(self._f.fileno(), [memoryview(out).cast("B")], (k * self.ncol + c0) * n * 8)
        if got != out.nbytes:
            raise OSError(f"the step log's chunk {k} was cut short ({got} of {out.nbytes} bytes)")
        return out

    def chunks(self, c0: int = 0, c1: int | None = None) -> Iterator[np.ndarray]:
        """``read(k, c0, c1)`` for every chunk, in order."""
        for k in range(self.n_chunks):
            yield self.read(k, c0, c1)

    def close(self) -> None:
        """Free the file (and the rows): nothing can be read afterwards."""
        self._f.close()
        self._kept.clear()
        self._buf = np.empty((self.ncol, 0))
        self._fill = self._done = 0
