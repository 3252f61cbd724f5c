"""StepLog keeps what the metrics need on disk in chunks, value for value as series_from_samples builds it."""

import errno
import os
import tempfile

import numpy as np
import pytest

from companion.control_loop import Sample
from companion.flight_metrics import series_from_samples
from companion.flight_steps import StepLog
from companion.types import AttitudeCommand, Reference, State, WrenchCommand

FIELDS = ("t", "t_us", "phase", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u")


def _samples(mode: str, n: int, seed: int = 7) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        st = State(t=1.234567 + i * 0.002, p=rng.normal(size=3), v=rng.normal(size=3), q=np.array([1.0, 0, 0, 0]),
                   omega=rng.normal(size=3), euler=rng.normal(size=3))
        ref = Reference(t=i * 0.002, p=rng.normal(size=3), v=np.zeros(3), a=np.zeros(3), yaw=float(rng.normal()))
        if mode == "attitude":
            q = rng.normal(size=4)
            cmd = AttitudeCommand(q_d=q / np.linalg.norm(q), thrust=float(rng.normal()))
            internals = {"euler_d": rng.normal(size=3)}
        else:
            cmd = WrenchCommand(thrust=float(rng.normal()), torque=rng.normal(size=3))
            internals = {"euler_d": rng.normal(size=3), "euler_d_filt": rng.normal(size=3)} if i % 3 else {}
        out.append(Sample(ref.t, st, ref, cmd, internals, ("takeoff", "spiral", "land")[i * 3 // n]))
    return out


def _same_series(a, b) -> None:
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y), f


@pytest.mark.parametrize("mode, chunk_rows", [("actuator", None), ("attitude", None), ("actuator", 97),
                                              ("actuator", 1)])
def test_steplog_series_equals_series_from_samples(mode, chunk_rows):
    smp = [s for s in _samples(mode, 3000) if mode == "attitude" or "euler_d" in s.internals]
    log = StepLog(mode, chunk_rows=chunk_rows)
    for s in smp:
        log.add(s, 1e-5)
    _same_series(log.series(), series_from_samples(smp, mode))
    assert len(log) == len(smp)
    st = np.concatenate(list(log.step_times()))
    assert st.shape == (len(smp),) and np.all(st == 1e-5)


def test_steplog_chunks_are_the_series_cut_in_chunk_rows():
    log = StepLog("actuator", chunk_rows=100)
    for s in _samples("actuator", 1050):
        log.add(s, 0.0)
    parts = list(log.chunks(("t", "u", "phase")))
    assert [len(p["t"]) for p in parts] == [100] * 10 + [50]
    ser = log.series()
    assert np.array_equal(np.concatenate([p["u"] for p in parts]), ser.u)
    assert all(p["u"].flags.c_contiguous for p in parts)
    names = log.phase_names()
    assert names == ["takeoff", "spiral", "land"] and log.phase_code("spiral") == 1 and log.phase_code("x") is None
    assert np.array_equal(np.array(names)[np.concatenate([p["phase"] for p in parts])], ser.phase)


def test_steplog_holds_one_chunk_in_memory_and_leaves_no_file_behind():
    before = set(os.listdir(tempfile.gettempdir()))
    log = StepLog("actuator", chunk_rows=500)
    for s in _samples("actuator", 5000):
        log.add(s, 0.0)
    assert log.resident_bytes == 500 * 23 * 8 and log.nbytes == 5000 * 23 * 8
    assert set(os.listdir(tempfile.gettempdir())) == before      # the file has no name
    log.close()
    assert set(os.listdir(tempfile.gettempdir())) == before


def test_a_step_log_that_cannot_write_keeps_its_rows_in_memory(monkeypatch):
    # GIVEN a disk that fills up after the first chunk
    log = StepLog("actuator", chunk_rows=100)
    calls = []

    def full(data):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return os.write(log._f._f.fileno(), data)
    monkeypatch.setattr(log._f._f, "write", full)
    smp = [s for s in _samples("actuator", 1000) if "euler_d" in s.internals]
    for s in smp:
        log.add(s, 0.0)
    # THEN the rows are all there, the ones the disk refused kept in memory, and it says why
    assert "No space left on device" in log.error
    _same_series(log.series(), series_from_samples(smp, "actuator"))
