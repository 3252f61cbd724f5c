"""Per-step columns for the post-flight metrics, kept compact (pure).

A controller step's ``Sample`` (state, reference, command, internals dict) costs ~4 KB; the
metrics need 22 numbers of it. ``StepLog`` keeps those numbers as the rows of ONE float64 array
(184 bytes per step: 55 MB for a 600 s flight at 500 Hz) and hands them to
``companion.flight_metrics`` as the same ``StepSeries`` that ``series_from_samples`` builds from
the samples themselves, value for value, its columns VIEWS into that array (no second copy).
The array is reserved for the expected steps up front and at least ``_MIN_BYTES`` big, so glibc
maps it with mmap: reserved rows cost resident memory only once written, and freeing it gives
the memory back to the system. The samples go to the recording as they are made.
"""

from __future__ import annotations

import numpy as np

from companion.control_loop import command_vector
from companion.flight_metrics import StepSeries, raw_attitude, tracked_attitude
from mavlink_defs.timebase import us_from_s

__all__ = ["StepLog"]

_MIN_BYTES = 32 << 20    # glibc serves a request this big with mmap whatever its dynamic threshold
# column layout: t, t_us (int64 bits), phase code, step wall time [s], p_d 3, p_est 3, euler_est 3, euler_cmd 3,
# euler_raw 3, u 4
_T, _TUS, _PH, _DT, _PD, _PE, _EE, _EC, _ER, _U, _NCOL = 0, 1, 2, 3, 4, 7, 10, 13, 16, 19, 23
# StepSeries float field → (first column, width)
_SERIES_COLS = {"t": (_T, 1), "p_d": (_PD, 3), "p_est": (_PE, 3), "euler_est": (_EE, 3),
                "euler_cmd": (_EC, 3), "euler_raw": (_ER, 3), "u": (_U, 4)}


def _rows(n: int) -> np.ndarray:
    """An uninitialised (≥ n, _NCOL) float64 array, at least ``_MIN_BYTES`` (mmap-backed)."""
    return np.empty((max(n, -(-_MIN_BYTES // (8 * _NCOL))), _NCOL))


class StepLog:
    """The metrics columns of every controller step of one flight.

    ``expected_steps``: how many steps the flight will likely make (reserved at once; the
    log doubles, one copy, if the flight makes more)."""

    def __init__(self, mode: str, expected_steps: int = 0) -> None:
        self.mode = mode
        self._a = _rows(expected_steps)
        self._n = 0
        self._phases: dict[str, int] = {}
        self.last = None                 # the last Sample (progress line)

    def __len__(self) -> int:
        return self._n

    def add(self, smp, step_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Keep one ``Sample`` (and its controller time ``step_s`` [s]); returns the tracked
        attitude command [rad] and command vector it computed (the recording uses them)."""
        i = self._n
        if i == len(self._a):
            grown = _rows(2 * i)
            grown[:i] = self._a
            self._a = grown
        row = self._a[i]
        euler_cmd = tracked_attitude(self.mode, smp.command, smp.internals)
        u = command_vector(smp.command)
        row[_T] = smp.t
        row[_TUS:_TUS + 1].view(np.int64)[0] = us_from_s(smp.state.t)
        row[_PH] = self._phases.setdefault(smp.phase, len(self._phases))
        row[_DT] = step_s
        row[_PD:_PD + 3] = smp.ref.p
        row[_PE:_PE + 3] = smp.state.p
        row[_EE:_EE + 3] = smp.state.euler
        row[_EC:_EC + 3] = euler_cmd
        row[_ER:_ER + 3] = raw_attitude(smp.internals, smp.ref.yaw)
        row[_U:_U + 4] = u
        self._n += 1
        self.last = smp
        return euler_cmd, u

    @property
    def nbytes(self) -> int:
        """Bytes of the rows written so far (what the log holds resident) [B]."""
        return self._n * self._a.itemsize * _NCOL

    def step_times(self) -> np.ndarray:
        """Controller step wall times [s], one per step (a view into the log)."""
        return self._a[:self._n, _DT]

    def series(self, release: bool = False) -> StepSeries:
        """The ``StepSeries`` of every step kept (as ``series_from_samples`` gives it); its
        columns are views into the log (``phase`` alone is built: the phase names).

        ``release``: the log lets go of its rows (it is empty afterwards: take ``step_times()``
        first); they live on in the series and are freed with it.
        """
        a = self._a[:self._n]
        out = {name: a[:, c] if w == 1 else a[:, c:c + w] for name, (c, w) in _SERIES_COLS.items()}
        names = np.array(sorted(self._phases, key=self._phases.get) or [""])
        phase = names[a[:, _PH].astype(np.int64)]
        t_us = a[:, _TUS:_TUS + 1].view(np.int64)[:, 0]
        if release:
            self._a = np.empty((0, _NCOL))
        return StepSeries(t_us=t_us, phase=phase, **out)
