"""``companion.replay.check`` compares every recorded setpoint, on an in-process recorded flight."""

from __future__ import annotations

import pytest

from companion.replay import check
from tests.replay_tamper import flown_stamps, tamper


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 1 s paper flight, in process (real SITL loop and companion loop), recorded by the companion."""
    from harness.engine import fly_in_process
    log = tmp_path_factory.mktemp("replay") / "flight.mcap"
    r = fly_in_process("paper", duration=1.0, log_path=str(log))
    assert r.completed
    return log, r


def test_check_compares_every_flown_setpoint_exactly(recorded):
    log, r = recorded
    res = check(log)
    assert res.exact
    # every controller step of the flight is a compared setpoint (the last one may answer the end)
    assert res.compared >= r.extra["steps"] - 1 and res.compared > 400, (res.compared, r.extra["steps"])


@pytest.mark.parametrize("which", ["first", "middle", "last"])
def test_one_changed_setpoint_anywhere_is_found(recorded, tmp_path, which):
    log, _ = recorded
    fly = flown_stamps(log)
    assert len(fly) == check(log).compared
    t_us = {"first": fly[0], "middle": fly[len(fly) // 2], "last": fly[-1]}[which]
    bad = tmp_path / "tampered.mcap"
    assert tamper(log, bad, t_us)
    res = check(bad)
    assert not res.exact and res.max_diff == pytest.approx(0.01, rel=1e-3), (which, res)
