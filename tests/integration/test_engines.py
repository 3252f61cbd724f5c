"""The in-process engine and a flight over UDP in lockstep give identical trajectories (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.flight import FlightOptions, fly
from harness.engine import fly_in_process

pytestmark = pytest.mark.integration


def _trajectory(res) -> np.ndarray:
    """(n, 15+) per controller step: FC time, p, v, q, ω as the companion received them, and the command."""
    rows = []
    for s in res.samples:
        cmd = s.command
        u = [cmd.thrust, *np.asarray(getattr(cmd, "torque", getattr(cmd, "q_d", ())))]
        rows.append(np.concatenate([[s.state.t], s.state.p, s.state.v, s.state.q, s.state.omega, u]))
    return np.array(rows)


@pytest.mark.parametrize("scenario,mode,duration", [("paper", "actuator", 3.0), ("delivery", "attitude", 6.0)])
def test_in_process_run_equals_udp_lockstep_run(scenario, mode, duration):
    a = _trajectory(fly_in_process(scenario, mode=mode, duration=duration))
    b = _trajectory(fly(FlightOptions(scenario=scenario, mode=mode, duration=duration, log_path="", progress=False)))
    assert a.shape == b.shape and len(a) > 100
    assert np.array_equal(a, b), f"first difference at t = {a[np.argmax(np.any(a != b, axis=1)), 0]}"
