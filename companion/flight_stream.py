"""A flight's metrics streamed over its ``StepLog``, chunk by chunk: ``flight_metrics.summarize``
bit for bit, in memory that does not grow with the flight (issue 14).

``summarize_log(log, truth, window_s, note)`` gives the ``Summary`` that
``summarize(log.series(), truth, window_s, note)`` gives (every value of the ``--json`` result,
``tests/companion/test_flight_stream.py``), holding one chunk of steps at a time and never a
whole column of the flight:

1. scan ``t``, ``t_us``, ``phase``: counts, spans, the metrics phase's rows (the spiral on
   missions, else every step), and the median step period of the steady-window check
   (``stream_stats.median``: a few more light passes);
2. the primary source's state at every step (truth interpolated to the steps, written to a
   ``ChunkFile`` of its own, or the estimate) and, from it, the first settling, the rows in the
   windows and the max position error;
3. the rows after the settling (a count: each sum must know how many values it adds);
4. every error column into accumulators (``stream_stats``) in numpy's summation order.

Errors, frames and units are ``flight_metrics``' (actual − desired, ENU [m], (roll, pitch, yaw)
[rad]). The streamed settling rules take a run of in-band steps from its first step, which is
``metrics.first_settling`` / ``settling_time`` when the flight time ``t`` never decreases (it is
the trajectory's clock). A log whose times do decrease (or are NaN) is summarised by
``summarize(log.series())`` instead: exact, but whole in memory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.chunk_file import ChunkFile
from companion.flight_metrics import Summary, assemble, make_contract, summarize
from companion.metrics import (
    AXES,
    BANDS,
    SETTLE_HOLD_S,
    FlightMetrics,
    WindowNotCovered,
    axis_error,
    check_span,
    stats_json,
)
from companion.stream_stats import AxisAccumulator, PairwiseSum, median
from companion.truth import TruthNotCovered, TruthSeries

__all__ = ["summarize_log"]


def _rows(c: dict, code: int | None) -> np.ndarray | slice:
    """The metrics phase's rows of chunk ``c``: every row (``code`` None) or that phase's."""
    return slice(None) if code is None else c["phase"] == code


@dataclass
class _Scan:
    """Pass 1: the steps' counts and spans; ``code`` the metrics phase (None: every step)."""
    code: int | None
    n: int = 0
    first: float = float("nan")     # t of the first and last step [s]
    last: float = float("nan")
    us_min: int = 0                 # FC time span [µs]
    us_max: int = 0
    monotone: bool = True           # t never decreases
    n_phase: int = 0
    phase_first: float = float("nan")
    phase_last: float = float("nan")


def _scan(log) -> _Scan:
    sp, to = log.phase_code("spiral"), log.phase_code("takeoff")
    sc = _Scan(code=sp if sp is not None and to is not None else None)   # metrics_phase's rule
    for c in log.chunks(("t", "t_us", "phase")):
        t, us = c["t"], c["t_us"]
        if not t.size:
            continue
        prev = sc.last if sc.n else t[0]
        sc.monotone &= bool(t[0] >= prev and np.all(t[1:] >= t[:-1]))
        sc.us_min = int(us.min()) if not sc.n else min(sc.us_min, int(us.min()))
        sc.us_max = int(us.max()) if not sc.n else max(sc.us_max, int(us.max()))
        if not sc.n:
            sc.first = t[0]
        sc.n += t.size
        sc.last = t[-1]
        tp = t[_rows(c, sc.code)]
        if tp.size:
            if not sc.n_phase:
                sc.phase_first = tp[0]
            sc.n_phase += tp.size
            sc.phase_last = tp[-1]
    return sc


def _tolerance(log, sc: _Scan) -> float:
    """``check_window``'s slack: 1.5 × the median step period of the metrics phase [s]."""
    if sc.n_phase < 2:
        return 0.0

    def diffs():
        prev = None
        for c in log.chunks(("t", "phase")):
            t = c["t"][_rows(c, sc.code)]
            if prev is not None and t.size:
                yield np.array([t[0] - prev])
            if t.size > 1:
                yield t[1:] - t[:-1]             # = np.diff
            if t.size:
                prev = t[-1]
    return 1.5 * float(median(diffs, sc.n_phase - 1))


class _FirstSettling:
    """``metrics.first_settling`` of the position errors fed a chunk at a time."""

    def __init__(self, band: float = BANDS[0], hold_s: float = SETTLE_HOLD_S) -> None:
        self.band, self.hold = band, hold_s
        self.found = None
        self.open = False            # a run of in-band steps is going on, from t_r
        self.t_r = None
        self.last = None

    def feed(self, t: np.ndarray, e: list[np.ndarray]) -> None:
        inside = np.abs(e[0]) <= self.band
        for k in (1, 2):
            inside &= np.abs(e[k]) <= self.band
        self.last = t[-1]
        if self.found is not None:
            return
        prev_in = np.concatenate(([self.open], inside[:-1]))
        start_t = np.concatenate(([self.t_r] if self.open else [], t[inside & ~prev_in]))
        end_t = t[~inside & prev_in]             # the first step out of each run
        ok = np.flatnonzero(end_t > start_t[:end_t.size] + self.hold)
        if ok.size:
            self.found = start_t[ok[0]]
            return
        self.open = bool(inside[-1])
        self.t_r = start_t[-1] if self.open else None

    def result(self) -> float:
        if self.found is not None:
            return float(self.found)
        if self.open and self.last >= self.t_r + self.hold:
            return float(self.t_r)
        return float("nan")


class _SettlingTime:
    """``metrics.settling_time`` of one error column fed a chunk at a time."""

    def __init__(self, band: float) -> None:
        self.band = band
        self.t0 = None
        self.any_out = False
        self.t_next = None           # t of the step after the last one out of the band
        self.pending = False         # that step is in the next chunk

    def feed(self, t: np.ndarray, e: np.ndarray) -> None:
        if self.t0 is None:
            self.t0 = t[0]
        out = np.flatnonzero(np.abs(e) > self.band)
        if out.size:
            self.any_out = True
            j = out[-1] + 1
            self.pending = j >= t.size
            self.t_next = None if self.pending else t[j]
        elif self.pending:
            self.t_next, self.pending = t[0], False

    def result(self) -> float:
        if not self.any_out:
            return float(self.t0) if self.t0 is not None else float("nan")
        return float("nan") if self.pending else float(self.t_next)


class _Overshoot:
    """``metrics.overshoot`` of one error column fed a chunk at a time."""

    def __init__(self) -> None:
        self.e0 = None
        self.maxima: list = []

    def feed(self, e: np.ndarray) -> None:
        if self.e0 is None:
            self.e0 = e[0]
        self.maxima.append(np.max(-np.sign(self.e0) * e))

    def result(self) -> float:
        if self.e0 is None or self.e0 == 0.0:
            return 0.0
        return float(max(0.0, np.max(np.array(self.maxima))))


class _Effort:
    """``metrics._effort`` (∫‖u‖² dt, Σ|Δu|) of n commands (n, k) fed a chunk at a time."""

    def __init__(self, n: int, k: int = 4) -> None:
        self.n = n
        self.sq, self.tv = PairwiseSum(n), PairwiseSum(max(n - 1, 0) * k)
        self.t = np.empty(0)          # the last two times [s], the last row's ‖u‖² and u
        self.sq_last = np.empty(0)
        self.u_last = np.empty((0, k))

    def feed(self, t: np.ndarray, u: np.ndarray) -> None:
        if self.n < 2 or not t.size:
            return
        ts = np.concatenate((self.t[-1:], t))
        sq = np.concatenate((self.sq_last, np.sum(u * u, axis=1)))
        self.sq.feed(sq[:-1] * (ts[1:] - ts[:-1]))
        du = np.subtract(np.concatenate((self.u_last, u))[1:], np.concatenate((self.u_last, u))[:-1])
        self.tv.feed(np.abs(du, out=du))
        self.t = np.concatenate((self.t, t))[-2:]
        self.sq_last, self.u_last = sq[-1:], u[-1:]

    def result(self) -> tuple[float, float]:
        if self.n < 2:
            return float("nan"), float("nan")
        t1, t0 = self.t[-1], self.t[-2]
        self.sq.feed(self.sq_last * ((t1 + (t1 - t0)) - t1))     # the last step as long as the one before
        return float(self.sq.total()), float(self.tv.total())


class _Metrics:
    """``metrics.compute_metrics`` over ``n`` rows fed a chunk at a time: per axis the whole
    rows' and the window's (``n_win`` rows, ``win`` [s]; not ``covered``: NaN) statistics,
    settling time and overshoot; the effort when ``effort``."""

    def __init__(self, n: int, win: tuple[float, float], covered: bool, n_win: int, effort: bool) -> None:
        self.n, self.win, self.covered = n, win, covered
        self.axes = [AxisAccumulator(n) for _ in AXES]
        self.waxes = [AxisAccumulator(n_win if covered else 0) for _ in AXES]
        self.settle = [_SettlingTime(b) for b in BANDS]
        self.over = [_Overshoot() for _ in AXES]
        self.effort = _Effort(n) if effort else None

    def feed(self, i: int, t: np.ndarray, e: np.ndarray) -> None:
        """Axis ``AXES[i]``'s errors ``e`` at times ``t`` [s] (the chunk's rows of this selection)."""
        self.axes[i].feed(e)
        if self.covered:
            self.waxes[i].feed(e[(t >= self.win[0]) & (t <= self.win[1])])
        self.settle[i].feed(t, e)
        self.over[i].feed(e)

    def result(self) -> FlightMetrics:
        effort, tv = self.effort.result() if self.effort is not None else (float("nan"), float("nan"))
        return FlightMetrics(axes={a: acc.stats() for a, acc in zip(AXES, self.axes)},
                             window_axes={a: acc.stats() for a, acc in zip(AXES, self.waxes)}, window=self.win,
                             settling_time={a: s.result() for a, s in zip(AXES, self.settle)},
                             overshoot={a: o.result() for a, o in zip(AXES, self.over)}, effort=effort,
                             total_variation=tv, n_samples=self.n, window_covered=self.covered)


class _Source:
    """``metrics.source_stats`` of one source: per axis its errors over the metrics phase's
    ``n`` rows and over the ``n_after`` of them after the first settling (None: never settled)."""

    def __init__(self, n: int, n_after: int | None, axes: range = range(6)) -> None:
        self.axes = axes
        self.whole = {i: AxisAccumulator(n) for i in axes}
        self.after = None if n_after is None else {i: AxisAccumulator(n_after) for i in axes}

    def feed(self, i: int, e: np.ndarray, after: np.ndarray | None) -> None:
        self.whole[i].feed(e)
        if self.after is not None:
            self.after[i].feed(e[after])

    def result(self) -> tuple[dict, dict | None]:
        whole = {AXES[i]: stats_json(self.whole[i].stats()) for i in self.axes}
        return whole, None if self.after is None else {AXES[i]: stats_json(self.after[i].stats())
                                                       for i in self.axes}


def _window(window_s: tuple[float, float], sc: _Scan) -> tuple[float, float]:
    """The steady window [s] as ``summarize`` puts it: from the spiral's start on missions."""
    if sc.code is None:
        return float(window_s[0]), float(window_s[1])
    return float(sc.phase_first + window_s[0]), float(sc.phase_first + window_s[1])


def _truth_covers(truth: TruthSeries | None, sc: _Scan, notes: list[str]) -> bool:
    """Whether truth spans every step (``evaluate``'s test, and its note when it does not)."""
    if truth is None:
        return False
    try:
        truth.at(np.array([sc.us_min, sc.us_max], dtype=np.int64))    # the span check alone
    except TruthNotCovered as e:
        notes.append(f"truth not used: {e}")
        return False
    return True


def _primary(c: dict, truth, src: ChunkFile | None, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Chunk ``k``'s primary state: position (m, 3) ENU [m] and Euler (m, 3) [rad]. Truth is
    interpolated once (``truth`` given: into ``src``) and read back from ``src`` after."""
    if src is None:
        return c["p_est"], c["euler_est"]
    if truth is not None:
        p, eu = truth.at(c["t_us"])
        src.append(np.hstack((p, eu)))
        return p, eu
    b = src.read(k)
    return np.ascontiguousarray(b[:3].T), np.ascontiguousarray(b[3:].T)


def _sources(log, truth, src: ChunkFile | None, sc: _Scan, win: tuple[float, float]):
    """Pass 2: (first settling [s] or NaN, metrics-phase rows in ``win``, rows in the whole
    flight's span, max position error [m] over the metrics phase)."""
    settle = _FirstSettling()
    n_win = n_span = 0
    best = []
    for k, c in enumerate(log.chunks(("t", "t_us", "phase", "p_d", "p_est", "euler_est", "euler_cmd"))):
        p, eu = _primary(c, truth, src, k)
        rows = _rows(c, sc.code)
        t = c["t"][rows]
        n_span += int(np.count_nonzero((c["t"] >= sc.first) & (c["t"] <= sc.last)))
        if not t.size:
            continue
        settle.feed(t, [axis_error(i, p, c["p_d"], eu, c["euler_cmd"], rows=rows) for i in range(3)])
        n_win += int(np.count_nonzero((t >= win[0]) & (t <= win[1])))
        best.append(np.linalg.norm(p[rows] - c["p_d"][rows], axis=1).max())
    return settle.result(), n_win, n_span, float(np.max(np.array(best)))


def _errors(log, src: ChunkFile | None, sc: _Scan, settled_from: float | None, acc: dict) -> None:
    """Pass 4: every error column of every chunk into the accumulators ``acc``."""
    fields = ("t", "phase", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u")
    for k, c in enumerate(log.chunks(fields)):
        p, eu = _primary(c, None, src, k)
        rows = _rows(c, sc.code)
        t = c["t"][rows]
        after = None if settled_from is None else t >= settled_from
        for i in range(6):
            if acc["whole"] is not None:
                acc["whole"].feed(i, c["t"], axis_error(i, p, c["p_d"], eu, c["euler_cmd"]))
            if not t.size:
                continue
            e_est = axis_error(i, c["p_est"], c["p_d"], c["euler_est"], c["euler_cmd"], rows=rows)
            acc["est"].feed(i, e_est, after)
            e = e_est
            if acc["true"] is not None:
                e = axis_error(i, p, c["p_d"], eu, c["euler_cmd"], rows=rows)
                acc["true"].feed(i, e, after)
            acc["m"].feed(i, t, e)
            if i >= 3:
                acc["raw"].feed(i, axis_error(i, p, c["p_d"], eu, c["euler_raw"], rows=rows), None)
        if t.size:
            acc["m"].effort.feed(t, c["u"][rows])


def _count_after(log, sc: _Scan, settled_from: float | None) -> int | None:
    """Pass 3: the metrics phase's rows from the first settling on (None: never settled)."""
    if settled_from is None:
        return None
    return sum(int(np.count_nonzero(c["t"][_rows(c, sc.code)] >= settled_from)) for c in log.chunks(("t", "phase")))


def summarize_log(log, truth: TruthSeries | None, window_s: tuple[float, float], note: str | None = None,
                  require_window: bool = False) -> Summary:
    """``flight_metrics.summarize(log.series(), truth, window_s, note, require_window)`` of a
    ``StepLog``, computed a chunk at a time (the module docstring gives the passes)."""
    sc = _scan(log)
    if not sc.monotone or not sc.n:
        return summarize(log.series(), truth, window_s, note, require_window)
    notes = [note] if note else []
    use_truth = _truth_covers(truth, sc, notes)
    src = ChunkFile(6, log.chunk_rows) if use_truth else None
    try:
        win = _window(window_s, sc)
        tol = _tolerance(log, sc)

        def check():
            check_span(sc.n_phase, sc.phase_first, sc.phase_last, tol, win)
        covered = _covered(check, require_window)
        ts, n_win, n_span, max_err = _sources(log, truth if use_truth else None, src, sc, win)
        settled_from = float(ts) if np.isfinite(ts) else None
        n_after = _count_after(log, sc, settled_from)
        spiral = sc.code is not None
        acc = {"est": _Source(sc.n_phase, n_after), "true": _Source(sc.n_phase, n_after) if use_truth else None,
               "raw": _Source(sc.n_phase, None, range(3, 6)),
               "m": _Metrics(sc.n_phase, win, covered, n_win, effort=True),
               "whole": _Metrics(sc.n, (float(sc.first), float(sc.last)), True, n_span, False) if spiral else None}
        _errors(log, src, sc, settled_from, acc)
    finally:
        if src is not None:
            src.close()
    c = make_contract("truth" if use_truth else "estimate", settled_from, acc["est"].result(),
                      acc["true"].result() if use_truth else None, acc["raw"].result()[0])
    whole = acc["whole"].result().to_json() if spiral else None
    return assemble(acc["m"].result(), c, notes, "spiral" if spiral else "whole", whole, check, max_err)


def _covered(check, require_window: bool) -> bool:
    """``compute_metrics``' window test: covered, or not (raised when ``require_window``)."""
    try:
        check()
    except WindowNotCovered:
        if require_window:
            raise
        return False
    return True
