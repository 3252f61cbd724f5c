"""The in-process engine and a flight over UDP in lockstep give identical trajectories (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.flight import FlightOptions, fly
from companion.flight_metrics import CONTRACT_KEYS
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
    ra = fly_in_process(scenario, mode=mode, duration=duration)
    rb = fly(FlightOptions(scenario=scenario, mode=mode, duration=duration, log_path="", progress=False))
    a, b = _trajectory(ra), _trajectory(rb)
    assert a.shape == b.shape and len(a) > 100
    assert np.array_equal(a, b), f"first difference at t = {a[np.argmax(np.any(a != b, axis=1)), 0]}"
    # and the same truth metrics: the runner's truth records in process, the SITL's recording over UDP
    ja, jb = ra.to_json(), rb.to_json()
    assert ja["metrics_source"] == jb["metrics_source"] == "truth"
    for k in CONTRACT_KEYS + ("metrics", "steady"):
        assert ja[k] == jb[k], k


def test_in_process_recording_carries_the_truth_for_report(tmp_path):
    from companion.report import report
    log = tmp_path / "inproc.mcap"
    r = fly_in_process("paper", mode="actuator", duration=1.0, log_path=str(log))
    _, js, _ = report(log)
    assert js["metrics_source"] == r.metrics_source == "truth"
    for k in CONTRACT_KEYS:
        assert js[k] == getattr(r, k), k
