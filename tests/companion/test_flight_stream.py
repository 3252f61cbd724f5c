"""summarize_log (streamed over a StepLog's chunks) gives summarize's Summary bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from companion.control_loop import Sample
from companion.flight_metrics import summarize
from companion.flight_steps import StepLog
from companion.flight_stream import summarize_log
from companion.metrics import WindowNotCovered
from companion.truth import TruthSeries
from companion.types import Reference, State, WrenchCommand
from tests.exact import assert_same

DT = 0.002          # s: 500 Hz steps
T0_US = 5_000_000   # FC time of the first step [µs]


def _truth(n_steps: int) -> TruthSeries:
    """50 Hz truth over the steps: a smooth wobble, quaternions normalised."""
    n = int(n_steps * DT / 0.02) + 2
    t = np.arange(n) * 0.02
    p = np.stack([np.sin(t), np.cos(0.5 * t), 0.1 * t], axis=1)
    q = np.stack([np.ones(n), 0.1 * np.sin(t), 0.1 * np.cos(t), 0.05 * np.sin(2 * t)], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return TruthSeries(t_us=T0_US + np.arange(n, dtype=np.int64) * 20_000, p=p, v=np.gradient(p, 0.02, axis=0),
                       q=q, q_dot=np.gradient(q, 0.02, axis=0))


def _deviation(t: np.ndarray, kind: str, rng) -> np.ndarray:
    """(n, 3) position error [m] designed to settle (or not) in a given way."""
    base = 0.05 * np.exp(-t / 0.8)[:, None] * np.sin(7 * t)[:, None] + 0.004 * rng.normal(size=(t.size, 3))
    if kind == "bursts":        # in the band, but leaving it every 0.9 s: settles only after the last burst
        base[(t % 0.9 < 0.01) & (t < 5.0)] += 0.03
    elif kind == "never":
        base += 0.03
    elif kind == "late":        # settles in the last 1.2 s, a run still open at the end
        base[t < t[-1] - 1.2] += 0.03
    elif kind == "zero":        # no error at all at the start (overshoot's e[0] == 0 case)
        base[:50] = 0.0
    elif kind == "hold":        # in the band; out at every 513th step until the 4th: runs of exactly 512
        base = 0.004 * rng.normal(size=(t.size, 3)).clip(-2, 2)
        base[[0, 513, 1026, 1539], 0] = 0.05
    return base


def _log(n: int, phases: tuple[str, ...], kind: str, truth: TruthSeries, chunk_rows: int | None,
         seed: int = 5, t_of=lambda t: t, dt: float = DT) -> StepLog:
    rng = np.random.default_rng(seed)
    t = t_of(np.arange(n) * dt)
    t_us = T0_US + np.round(np.arange(n) * dt * 1e6).astype(np.int64)
    p_true, _ = truth.at(t_us)
    p_d = p_true - _deviation(t, kind, rng)
    log = StepLog("actuator", chunk_rows=chunk_rows)
    for i in range(n):
        st = State(t=t_us[i] * 1e-6, p=p_d[i] + 0.01 * rng.normal(size=3), v=np.zeros(3),
                   q=np.array([1.0, 0, 0, 0]), omega=np.zeros(3), euler=0.05 * rng.normal(size=3))
        ref = Reference(t=t[i], p=p_d[i], v=np.zeros(3), a=np.zeros(3), yaw=0.0)
        euler_d = 0.05 * rng.normal(size=3) + np.array([0, 0, 3.1 if i % 2 else -3.1])   # yaw wraps
        smp = Sample(t[i], st, ref, WrenchCommand(thrust=9.0 + rng.normal(), torque=rng.normal(size=3)),
                     {"euler_d": euler_d, "euler_d_filt": euler_d + 0.001}, phases[i * len(phases) // n])
        log.add(smp, 1e-4 * rng.random())
    return log


def _summaries_equal(a, b) -> None:
    for f in ("metrics", "steady", "extra", "contract"):
        assert_same(getattr(a, f), getattr(b, f), f)
    assert_same(a.table.to_json(), b.table.to_json(), "table")


MISSION = ("takeoff", "spiral", "land")


@pytest.mark.parametrize("phases", [MISSION, ("spiral",)], ids=["mission", "one-phase"])
@pytest.mark.parametrize("kind", ["bursts", "never", "late", "zero"])
@pytest.mark.parametrize("chunk_rows", [97, None])
def test_streamed_summary_is_summarize(phases, kind, chunk_rows):
    n = 4500 if phases == MISSION else 3000
    tr = _truth(n)
    log = _log(n, phases, kind, tr, chunk_rows)
    for truth, window in ((tr, (0.5, 2.0)), (None, (0.5, 2.0)), (tr, (1.0, 60.0))):
        ref = summarize(log.series(), truth, window, note="a note")
        _summaries_equal(ref, summarize_log(log, truth, window, note="a note"))
    if kind == "bursts":
        assert ref.contract["settled_from_s"] is not None and ref.contract["truth_settled"] is not None
    if kind == "never":
        assert ref.contract["settled_from_s"] is None


def test_streamed_summary_with_one_row_chunks_is_summarize():
    n = 900
    tr = _truth(n)
    log = _log(n, MISSION, "bursts", tr, 1)
    _summaries_equal(summarize(log.series(), tr, (0.1, 0.5)), summarize_log(log, tr, (0.1, 0.5)))


def test_streamed_summary_without_covering_truth_says_so_as_summarize_does():
    n = 2000
    tr = _truth(n // 2)                          # truth ends half-way through the flight
    log = _log(n, MISSION, "bursts", _truth(n), 64)
    ref, got = summarize(log.series(), tr, (0.5, 1.0)), summarize_log(log, tr, (0.5, 1.0))
    _summaries_equal(ref, got)
    assert got.contract["metrics_source"] == "estimate" and "truth not used" in got.extra["metrics_notes"][0]


def test_streamed_summary_raises_for_a_required_window_it_does_not_cover():
    n = 1500
    tr = _truth(n)
    log = _log(n, ("spiral",), "bursts", tr, 100)
    with pytest.raises(WindowNotCovered) as a:
        summarize(log.series(), tr, (1.0, 60.0), require_window=True)
    with pytest.raises(WindowNotCovered) as b:
        summarize_log(log, tr, (1.0, 60.0), require_window=True)
    assert str(a.value) == str(b.value)


@pytest.mark.parametrize("n, phases, jitter", [(2500, MISSION, 3e-4), (1001, ("spiral",), 0.0)],
                         ids=["irregular", "ends-at-2s"])
def test_streamed_summary_at_awkward_step_times_is_summarize(n, phases, jitter):
    # step times off the grid (a loaded companion's), or a flight whose last step is at 2.0 s: the
    # effort's last step (t + Δ) − t is then not Δ (2.0 + 0.002 rounds to the next binade's grid)
    tr = _truth(n)
    log = _log(n, phases, "late", tr, 97, t_of=lambda t: t + jitter * np.sin(37.0 * t))
    _summaries_equal(summarize(log.series(), tr, (0.5, 1.5)), summarize_log(log, tr, (0.5, 1.5)))


def test_a_run_of_exactly_the_hold_is_not_settled_as_summarize_says():
    # GIVEN times on a binary grid (1/512 s) and in-band runs exactly 1 s (512 steps) long between
    # excursions, then longer ones: t_out == t_start + hold exactly, which is not "settled"
    n = 4000
    tr = _truth(n)
    log = _log(n, ("spiral",), "hold", tr, 97, dt=1.0 / 512)
    ref = summarize(log.series(), tr, (0.5, 2.0))
    _summaries_equal(ref, summarize_log(log, tr, (0.5, 2.0)))
    assert ref.contract["settled_from_s"] == pytest.approx(3 * 513 / 512 + 1 / 512)


def test_a_log_whose_time_goes_back_is_summarised_whole():
    # GIVEN flight times that step back once (the streamed settling rules assume they never do)
    n = 1200
    tr = _truth(n)
    log = _log(n, ("spiral",), "bursts", tr, 100, t_of=lambda t: np.where(t > 1.0, t - 0.5, t))
    _summaries_equal(summarize(log.series(), tr, (0.2, 0.9)), summarize_log(log, tr, (0.2, 0.9)))
