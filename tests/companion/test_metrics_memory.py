"""Post-flight metrics in bounded memory, value for value (issue 14: a 600 s flight under 300 MB).

A 600 s flight at 500 Hz keeps 300k steps (55 MB in ``StepLog``). The metrics used to copy them
all once more (``series``), interpolate truth for every step at once and hold (n, 6) error arrays:
a 366.9 MB peak. Now ``series`` gives views into the log, ``TruthSeries.at`` works in chunks and
the errors are computed one column at a time; the values are the same bit for bit.
"""

from __future__ import annotations

import tracemalloc
import types

import numpy as np
import pytest

import companion.truth as truth_mod
from companion.control_loop import Sample
from companion.flight_metrics import summarize
from companion.flight_result import build_result
from companion.flight_steps import StepLog
from companion.truth import TruthSeries
from companion.types import Reference, State, WrenchCommand

N_STEPS = 120_000        # 240 s at 500 Hz
DT_US = 2000


def _truth(n_steps: int, seed: int = 3) -> TruthSeries:
    """50 Hz truth over ``n_steps`` 2 ms steps: a smooth wobble, quaternions normalised."""
    rng = np.random.default_rng(seed)
    n = n_steps * DT_US // 20_000 + 2
    t = np.arange(n) * 0.02
    p = np.stack([np.sin(t), np.cos(0.5 * t), 0.1 * t], axis=1) + 1e-3 * rng.normal(size=(n, 3))
    q = np.stack([np.ones(n), 0.1 * np.sin(t), 0.1 * np.cos(t), 0.05 * np.sin(2 * t)], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return TruthSeries(t_us=np.arange(n, dtype=np.int64) * 20_000, p=p, v=np.gradient(p, 0.02, axis=0), q=q,
                       q_dot=np.gradient(q, 0.02, axis=0))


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
        log.add(smp, 1e-4)
    return log


def test_truth_at_in_chunks_is_bit_for_bit_the_whole_computation(monkeypatch):
    tr = _truth(5000)
    t_us = np.arange(5000, dtype=np.int64) * DT_US + 777
    t_us[-1] = tr.t_us[-1]
    p1, e1 = tr._at(t_us)                                  # every time at once, as before the chunks
    for chunk in (7, 4096, 1 << 30):                       # chunks that split every boundary, one chunk
        monkeypatch.setattr(truth_mod, "AT_CHUNK", chunk)
        p2, e2 = tr.at(t_us)
        assert np.array_equal(p1, p2) and np.array_equal(e1, e2), chunk


def test_released_series_is_the_series_and_empties_the_log():
    log = _log(20_000)
    a = log.series()
    st = log.step_times()
    b = log.series(release=True)
    for f in ("t", "t_us", "phase", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and np.array_equal(x, y), f
    assert st.shape == (20_000,) and len(log) == 20_000 and log._a.size == 0


@pytest.fixture(scope="module", params=["mission", "whole"])
def long_flight(request):
    """A mission (metrics over the spiral: masked rows) or one phase (metrics over every step)."""
    phases = ("takeoff", "spiral", "land") if request.param == "mission" else ("fly",)
    return request.param, _log(N_STEPS, phases=phases), _truth(N_STEPS)


def test_post_flight_metrics_need_little_more_than_the_step_log(long_flight):
    kind, log, tr = long_flight
    held = log.nbytes
    ref = summarize(log.series(), tr, (10.0, 30.0))             # the values to keep (the log stays)
    run = types.SimpleNamespace(payload=None, fly_wall=1.0, fly_sim=1.0, completed=True, t_fc=240.0)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    res = build_result(("s", "c", "actuator"), run, log, (tr, None), (10.0, 30.0), {}, 1.0, None)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    # the series are views into the log and the errors come one column at a time: the truth
    # interpolated at every step, the phase names and column-sized temporaries come on top: 0.81 x
    # the log's bytes on a mission, 0.70 x in one phase (an (n, 6) error array kept: 0.81 x).
    # Before: 1.7 x (the log copied into the series, (n, 6) errors), 2.65 x before that (the log
    # copied whole, truth interpolated for every step at once)
    print(f"post-flight peak {peak / held:.3f} x the log's {held / 2**20:.1f} MB")
    assert peak <= (0.85 if kind == "mission" else 0.75) * held, (peak / 2**20, held / 2**20)
    assert res.metrics == ref.metrics and res.extra["max_position_error_m"] == ref.extra["max_position_error_m"]
    assert {k: getattr(res, k) for k in ref.contract} == ref.contract
