"""Medians and spreads over several flights of one ``companion fidelity`` side."""

from __future__ import annotations

import pytest

from companion.fidelity_runs import median_metrics, spread


def _side(x, rise, source="truth"):
    return {"meta": {"peer": "PX4 SIH"}, "steps_source": source,
            "rmse": {"truth": {"x": x, "yaw": None}}, "steps": {"roll": {"rise_s": rise}},
            "thrust_points": [[0.4, 1.0]]}


def test_one_flight_is_returned_unchanged():
    s = _side(0.1, 0.4)
    assert median_metrics([s]) is s


def test_every_number_is_the_median_over_the_flights_and_the_rest_is_the_first_flights():
    runs = [_side(0.30, 0.40), _side(0.10, 0.50, "estimate"), _side(0.20, None)]
    m = median_metrics(runs)
    assert m["rmse"]["truth"]["x"] == pytest.approx(0.20)        # median, not mean (0.2) or first (0.3)
    assert m["steps"]["roll"]["rise_s"] == pytest.approx(0.45)   # the flight without the figure is left out
    assert m["rmse"]["truth"]["yaw"] is None                     # no flight has it
    assert m["steps_source"] == "truth" and m["thrust_points"] == [[0.4, 1.0]]
    assert median_metrics([_side(1.0, 1.0), _side(3.0, 1.0), _side(100.0, 1.0)])["rmse"]["truth"]["x"] == 3.0


def test_spread_is_min_and_max_per_key():
    runs = [_side(0.30, 0.40), _side(0.10, float("nan")), _side(0.20, None)]
    sp = spread(runs, ("rmse.truth.x", "steps.roll.rise_s", "rmse.truth.yaw"))
    assert sp == {"rmse.truth.x": [0.10, 0.30], "steps.roll.rise_s": [0.40, 0.40], "rmse.truth.yaw": [None, None]}


def test_saved_references_are_numbered_after_the_first():
    from pathlib import Path

    from companion.fidelity import _numbered
    assert [_numbered(Path("d/px4_sih.mcap"), i).as_posix() for i in range(3)] == [
        "d/px4_sih.mcap", "d/px4_sih-2.mcap", "d/px4_sih-3.mcap"]
