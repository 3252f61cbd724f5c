"""Post-flight metrics in memory that does not grow with the flight (issue 14: flat companion memory).

The step log is on disk in chunks (``StepLog``), truth too (``TruthLog``), and the metrics are
streamed over both a chunk at a time (``flight_stream``, ``stream_stats``). So what
``build_result`` allocates stays the same for a flight three times as long. The in-memory path
(``in_memory=True``: every column loaded, as before issue 14) grows by ~480 bytes a step here.
"""

from __future__ import annotations

import tracemalloc
import types

import numpy as np
import pytest

import companion.flight_steps as steps_mod
import companion.truth as truth_mod
import companion.truth_log as truth_log_mod
from companion.control_loop import Sample
from companion.flight_result import build_result
from companion.flight_steps import StepLog
from companion.truth import TruthSeries
from companion.truth_log import truth_log_from_records
from companion.types import Reference, State, WrenchCommand
from mavlink_defs.frames import quat_from_euler

DT_US = 2000      # 500 Hz steps
N_STEPS = 10_000  # 20 s; the long flight has 3 x as many


def _truth_records(n_steps: int):
    """50 Hz /sitl/truth-like records (NED/FRD) spanning ``n_steps`` steps, one at a time (as read
    from a recording)."""
    for k in range(n_steps * DT_US // 20_000 + 2):
        t = k * 0.02
        yield (k * 20_000_000, {"p_ned": [np.cos(0.5 * t), np.sin(t), -0.1 * t], "v_ned": [0.0, 1.0, -0.1],
                                "q": list(quat_from_euler((0.1 * np.sin(t), 0.1 * np.cos(t), 0.05 * t))),
                                "omega_frd": [0.1, 0.0, 0.05]})


def _log(n_steps: int, seed: int = 5, phases: tuple[str, ...] = ("takeoff", "spiral", "land")) -> StepLog:
    rng = np.random.default_rng(seed)
    log = StepLog("actuator")
    for i in range(n_steps):
        t = i * DT_US * 1e-6
        st = State(t=t, p=rng.normal(size=3), v=np.zeros(3), q=np.array([1.0, 0, 0, 0]), omega=np.zeros(3),
                   euler=0.1 * rng.normal(size=3))
        ref = Reference(t=t, p=rng.normal(size=3), v=np.zeros(3), a=np.zeros(3), yaw=0.0)
        smp = Sample(t, st, ref, WrenchCommand(thrust=1.0, torque=rng.normal(size=3)),
                     {"euler_d": rng.normal(size=3), "euler_d_filt": rng.normal(size=3)},
                     phases[i * len(phases) // n_steps])
        log.add(smp, 1e-4 * rng.random())
    return log


_MEASURED: dict = {}


def _peak_mb(n_steps: int, in_memory: bool) -> tuple[float, dict]:
    """(the peak [MB] tracemalloc sees from the first step to the result, the result's JSON
    without its wall time); measured once per case."""
    if (n_steps, in_memory) not in _MEASURED:
        _MEASURED[n_steps, in_memory] = _measure(n_steps, in_memory)
    return _MEASURED[n_steps, in_memory]


def _measure(n_steps: int, in_memory: bool) -> tuple[float, dict]:
    run = types.SimpleNamespace(payload=None, fly_wall=1.0, fly_sim=1.0, completed=True, t_fc=n_steps * 2e-3)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    log = _log(n_steps)
    truth = truth_log_from_records(_truth_records(n_steps))
    res = build_result(("s", "c", "actuator"), run, log, (truth, None), (10.0, 30.0), {}, 1.0, None,
                       in_memory=in_memory)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    js = res.to_json()
    js.pop("wall_s")
    return peak / 2**20, js


def test_truth_at_in_chunks_is_bit_for_bit_the_whole_computation(monkeypatch):
    rng = np.random.default_rng(3)
    n = 5000
    t = np.arange(n) * 0.02
    p = np.stack([np.sin(t), np.cos(0.5 * t), 0.1 * t], axis=1) + 1e-3 * rng.normal(size=(n, 3))
    q = np.stack([np.ones(n), 0.1 * np.sin(t), 0.1 * np.cos(t), 0.05 * np.sin(2 * t)], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    tr = TruthSeries(t_us=np.arange(n, dtype=np.int64) * 20_000, p=p, v=np.gradient(p, 0.02, axis=0), q=q,
                     q_dot=np.gradient(q, 0.02, axis=0))
    t_us = np.arange(5000, dtype=np.int64) * DT_US + 777
    p1, e1 = tr._at(t_us)                                  # every time at once, as before the chunks
    for chunk in (7, 4096, 1 << 30):                       # chunks that split every boundary, one chunk
        monkeypatch.setattr(truth_mod, "AT_CHUNK", chunk)
        p2, e2 = tr.at(t_us)
        assert np.array_equal(p1, p2) and np.array_equal(e1, e2), chunk


@pytest.fixture(autouse=True)
def _small_chunks(monkeypatch):
    """Chunks of 4 s of steps and 10 s of truth: both flights span several (as a long flight does
    the 33 s and 82 s chunks), so the measure shows growth, not the step from one chunk to two."""
    monkeypatch.setattr(steps_mod, "CHUNK_ROWS", 2000)
    monkeypatch.setattr(truth_log_mod, "TRUTH_CHUNK_ROWS", 500)


def test_flight_memory_does_not_grow_with_the_flight():
    # GIVEN a 20 s and a 60 s flight's steps and truth, from the first step to the result
    short, j_short = _peak_mb(N_STEPS, in_memory=False)
    long, j_long = _peak_mb(3 * N_STEPS, in_memory=False)
    print(f"streamed: peak {short:.2f} MB (20 s), {long:.2f} MB (60 s)")
    # THEN the peak is a few chunks' worth (a step chunk, its fields and error columns, the
    # accumulators' buffers), the same for both (±1 MB: measured 5.0 and 4.2 MB); the in-memory
    # path's grows by ~10 MB from one to the other
    assert long < 10.0 and abs(long - short) < 1.5, (short, long)
    assert j_long["steps"] == 3 * N_STEPS and j_long["metrics_source"] == "truth"


def test_the_in_memory_path_grows_with_the_flight_and_gives_the_same_result():
    # the measure above can fail: the whole-array path's peak grows with the flight
    short, j_mem = _peak_mb(N_STEPS, in_memory=True)
    long, _ = _peak_mb(3 * N_STEPS, in_memory=True)
    print(f"in memory: peak {short:.2f} MB (20 s), {long:.2f} MB (60 s)")
    assert long - short > 6.0, (short, long)
    assert j_mem == _peak_mb(N_STEPS, in_memory=False)[1]


@pytest.mark.parametrize("n", [1, 2, 3])
def test_a_flight_of_a_few_steps_has_the_in_memory_result(n):
    _, j = _peak_mb(n, in_memory=False)
    assert j["steps"] == n and j == _peak_mb(n, in_memory=True)[1]
