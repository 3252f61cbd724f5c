"""TruthLog (truth on disk, in chunks) interpolates as TruthSeries does, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import companion.truth as truth_mod
from companion.truth import TruthNotCovered, truth_from_records
from companion.truth_log import TruthLog, truth_log_from_records
from mavlink_defs.frames import quat_from_euler


def _records(n: int, seed: int = 4, dt_ns: int = 20_000_000) -> list[tuple[int, dict]]:
    """50 Hz /sitl/truth-like records (NED/FRD): a wobbling, turning flight; some quaternions of
    the other sign (the double cover) so the interpolation's flip is exercised."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * dt_ns * 1e-9
        q = np.asarray(quat_from_euler((0.3 * np.sin(t), 0.2 * np.cos(1.3 * t), 0.7 * t)))
        if rng.random() < 0.2:
            q = -q
        out.append((k * dt_ns, {"p_ned": list(np.array([np.sin(t), t, -1 - 0.1 * t]) + 1e-3 * rng.normal(size=3)),
                                "v_ned": list(rng.normal(size=3)), "q": list(q),
                                "omega_frd": list(rng.normal(size=3))}))
    return out


@pytest.mark.parametrize("chunk_rows", [2, 3, 7, 4096])
@pytest.mark.parametrize("at_chunk", [5, 16384])
def test_truth_log_at_is_truth_series_at(chunk_rows, at_chunk, monkeypatch):
    monkeypatch.setattr(truth_mod, "AT_CHUNK", at_chunk)
    recs = _records(60)
    ref, log = truth_from_records(recs), TruthLog(chunk_rows=chunk_rows)
    for r in recs:
        log.add(*r)
    # every sample time, the last one, between samples, on chunk boundaries, in any order
    t_us = np.concatenate([ref.t_us, ref.t_us[:-1] + 7, ref.t_us[:-1] + 19_999, [ref.t_us[-1]] * 3])
    for tq in (t_us, np.sort(t_us), t_us[::-1], t_us[-1:], t_us[:1]):
        p1, e1 = ref.at(tq)
        p2, e2 = log.at(tq)
        assert np.array_equal(p1, p2) and np.array_equal(e1, e2)


def test_truth_log_refuses_times_outside_it_with_truth_series_words():
    recs = _records(10)
    ref, log = truth_from_records(recs), truth_log_from_records(recs)
    for tq in ([-1], [ref.t_us[-1] + 1], [0, 10**9]):
        with pytest.raises(TruthNotCovered) as a:
            ref.at(tq)
        with pytest.raises(TruthNotCovered) as b:
            log.at(tq)
        assert str(a.value) == str(b.value)
    with pytest.raises(TruthNotCovered, match="covers nothing"):
        TruthLog().at([0])


def test_truth_records_out_of_order_are_sorted_as_truth_series_sorts_them():
    recs = _records(30)
    shuffled = recs[10:] + recs[:10]
    ref, log = truth_from_records(shuffled), truth_log_from_records(shuffled)
    tq = ref.t_us[:-1] + 1234
    assert all(np.array_equal(a, b) for a, b in zip(ref.at(tq), log.at(tq)))
