"""harness.gains_check: gain sets side by side on held-out seeds."""

from __future__ import annotations

import pytest

from harness import gains_check
from harness.gains_check import _table, main, parse_seeds


def test_seeds_ranges_and_lists():
    assert parse_seeds("2-4") == [2, 3, 4]
    assert parse_seeds("1,5-6, 9") == [1, 5, 6, 9]
    for bad in ("", "3-1", "a", "-2", "1-x"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_table_gives_medians_and_who_won_each_seed():
    rows = [{"gains": g, "seed": s, "truth_m": t, "estimate_m": e, "completed": True}
            for g, s, t, e in (("a", 1, 0.5, 0.20), ("b", 1, 0.4, 0.25),
                               ("a", 2, 0.7, 0.30), ("b", 2, 0.6, 0.10),
                               ("a", 3, 0.2, 0.40), ("b", 3, 0.8, 0.35))]
    lines = _table(rows, ["a", "b"], [1, 2, 3])
    assert lines[-3].split()[:6] == ["median", "0.5000", "/", "0.3000", "0.6000", "/"]
    assert lines[-2] == "best on truth: a 1/3, b 2/3"
    assert lines[-1] == "best on estimate: a 1/3, b 2/3"


def test_every_gain_set_flies_every_seed(monkeypatch, capsys):
    flown = []

    def fake(job):
        flown.append(job)
        return {"gains": job[3], "seed": job[4], "truth_m": 0.1 * job[4], "estimate_m": 0.05, "completed": True}

    class Pool:                       # in-process, so the fake is what flies
        def __init__(self, **kw):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def map(self, f, jobs):
            return map(f, jobs)
    monkeypatch.setattr(gains_check, "fly_seed", fake)
    monkeypatch.setattr(gains_check, "ProcessPoolExecutor", Pool)
    assert main(["--gains", "delivery,px4_sih", "--seeds", "2-3"]) == 0
    assert sorted((j[3], j[4]) for j in flown) == [("delivery", 2), ("delivery", 3), ("px4_sih", 2), ("px4_sih", 3)]
    assert all(j[:3] == ("px4_sih", "hgdo-nn-afsmc", "attitude") for j in flown)
    assert "best on truth: delivery 2/2, px4_sih 0/2" in capsys.readouterr().out


def test_unknown_gains_is_one_line_before_any_flight(capsys):
    assert main(["--gains", "delivery,nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("harness.gains_check:") and "nope" in err[0]
