"""Real flights: the streamed metrics (StepLog and TruthLog on disk, flight_stream) give the
``--json`` result of the in-memory path of before issue 14, bit for bit, every key.

Each flight's ``build_result`` runs twice on the same steps: streamed (what ``fly`` returns) and
``in_memory=True`` with the truth read as it was (``companion.truth.read_truth`` /
``truth_from_records``: a ``TruthSeries`` in memory; in process the runner's tap keeps its
records for it). Chunks of 97 steps and 7 truth rows, so every flight spans many of both.
``test_engines`` checks that the tap's own ``TruthLog`` (no records kept) gives the UDP numbers.
"""

from __future__ import annotations

import pytest

import companion.flight as flight_mod
import companion.flight_steps as steps_mod
import companion.truth_log as truth_log_mod
from companion.flight import FlightOptions, fly
from companion.truth import read_truth, truth_from_records
import harness.engine as engine_mod
from harness.engine import fly_in_process
from tests.exact import assert_same

pytestmark = pytest.mark.integration


@pytest.fixture
def both_paths(monkeypatch):
    """Patches ``fly`` to compute each result both ways; returns {"old", "new", "steps"}."""
    class RecordsTap(engine_mod._TruthTap):      # in process: keep the records, for truth_from_records
        def __init__(self, records: bool = True) -> None:
            super().__init__(records=True)
    monkeypatch.setattr(engine_mod, "_TruthTap", RecordsTap)
    monkeypatch.setattr(steps_mod, "CHUNK_ROWS", 97)
    monkeypatch.setattr(truth_log_mod, "TRUTH_CHUNK_ROWS", 7)
    build, read_for = flight_mod.build_result, flight_mod.read_truth_for
    out: dict = {}

    def read_truth_for(records, sitl_log):
        out["old_truth"] = truth_from_records(records()) if records is not None else read_truth(sitl_log)
        return read_for(records, sitl_log)

    def build_result(names, run, steps, truth, *args):
        out["old"] = build(names, run, steps, (out["old_truth"], truth[1]), *args, in_memory=True).to_json()
        res = build(names, run, steps, truth, *args)
        out["new"], out["steps"] = res.to_json(), len(steps)
        return res
    monkeypatch.setattr(flight_mod, "read_truth_for", read_truth_for)
    monkeypatch.setattr(flight_mod, "build_result", build_result)
    return out


@pytest.mark.parametrize("scenario, mode, duration", [
    ("paper", "actuator", 3.0),        # settles at 1.57 s: the settled statistics are there
    ("paper", "attitude", 3.0),
    ("delivery", "actuator", 3.0),
    ("delivery", "attitude", None),    # the whole mission: takeoff, spiral (the metrics phase), land
])
def test_streamed_result_is_the_in_memory_result_in_process(both_paths, scenario, mode, duration):
    fly_in_process(scenario, mode=mode, duration=duration)
    assert both_paths["steps"] > 97 * 3
    assert_same(both_paths["old"], both_paths["new"])
    assert both_paths["new"]["metrics_source"] == "truth"
    if duration is None:
        assert both_paths["new"]["phase_metrics"] == "spiral" and both_paths["new"]["steady"]


def test_streamed_result_is_the_in_memory_result_over_udp(both_paths):
    fly(FlightOptions(scenario="paper", mode="actuator", duration=3.0, log_path="", progress=False))
    assert_same(both_paths["old"], both_paths["new"])
    assert both_paths["new"]["metrics_source"] == "truth" and both_paths["new"]["settled_from_s"] is not None
