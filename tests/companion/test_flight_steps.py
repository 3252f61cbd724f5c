"""StepLog keeps what the metrics need, value for value as series_from_samples builds it."""

import numpy as np
import pytest

from companion.control_loop import Sample
from companion.flight_metrics import series_from_samples
from companion import flight_steps
from companion.flight_steps import StepLog
from companion.types import AttitudeCommand, Reference, State, WrenchCommand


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


@pytest.mark.parametrize("mode, grows", [("actuator", False), ("attitude", False), ("actuator", True)])
def test_steplog_series_equals_series_from_samples(mode, grows, monkeypatch):
    smp = [s for s in _samples(mode, 20000) if mode == "attitude" or "euler_d" in s.internals]
    if grows:     # a flight longer than reserved: the rows double (100 → 25600), values kept
        monkeypatch.setattr(flight_steps, "_MIN_BYTES", 0)
    log = StepLog(mode, expected_steps=100)
    for s in smp:
        log.add(s, 1e-5)
    a, b = log.series(), series_from_samples(smp, mode)
    for f in ("t", "t_us", "phase", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y), f
    assert len(log) == len(smp) and log.step_times().shape == (len(smp),)


def test_steplog_costs_under_200_bytes_a_step_and_its_series_are_views():
    log = StepLog("actuator")
    for s in _samples("actuator", 9000):
        if "euler_d" in s.internals:
            log.add(s, 0.0)
    assert log.nbytes / len(log) == log._a.strides[0] <= 200
    assert log._a.nbytes >= flight_steps._MIN_BYTES        # big enough for glibc to mmap it
    ser = log.series()
    for f in ("t", "t_us", "p_d", "p_est", "euler_est", "euler_cmd", "euler_raw", "u"):
        assert np.shares_memory(getattr(ser, f), log._a), f    # no second copy of the log
    assert np.shares_memory(log.step_times(), log._a)
