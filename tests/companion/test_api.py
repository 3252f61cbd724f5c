"""``from companion import fly``: both engines, short flights, the documented series."""

import numpy as np
import pytest

from companion import fly
from companion.api import SERIES_KEYS

DURATION = 2.0


@pytest.fixture(scope="module")
def runs():
    return {e: fly(scenario="paper", duration=DURATION, seed=1, engine=e) for e in ("inprocess", "udp")}


@pytest.mark.parametrize("engine", ("inprocess", "udp"))
def test_result_has_the_documented_fields(runs, engine):
    r = runs[engine]
    assert r.completed
    assert r.log is None and r.metrics["log"] is None
    assert r.metrics["metrics_source"] == "truth" and set(r.metrics["truth"]) == {
        "x",
        "y",
        "z",
        "roll",
        "pitch",
        "yaw",
    }
    assert set(r.series) == set(SERIES_KEYS)
    n = len(r.series["t"])
    assert n == r.metrics["steps"] > 0
    widths = {
        "p": 3,
        "p_ref": 3,
        "euler": 3,
        "euler_ref": 3,
        "p_true": 3,
        "euler_true": 3,
        "command": 4,
        "applied": 4,
        "d_hat": 6,
        "d_true": 6,
    }
    for k, w in widths.items():
        assert r.series[k].shape == (n, w), k
        assert np.all(np.isfinite(r.series[k])), k
    assert r.series["t"][-1] == pytest.approx(DURATION, abs=0.01)


def test_series_frames_and_units_agree(runs):
    s = runs["inprocess"].series
    # hovering-ish flight of a 2 kg vehicle: applied thrust ≈ m g [N], the command's first column in N too
    assert 10.0 < np.median(s["applied"][:, 0]) < 30.0
    assert np.median(np.abs(s["applied"][:, 0] - s["command"][:, 0])) < 1.0
    # the estimate tracks the truth (same frame, ENU, m); the reference is near both
    assert np.max(np.abs(s["p"] - s["p_true"])) < 0.05
    assert np.max(np.linalg.norm(s["p"] - s["p_ref"], axis=1)) < 1.0
    # d̂ and the true disturbance in one frame and unit: the translational estimate converges
    tail = s["t"] > 1.0
    assert np.max(np.abs(s["d_hat"][tail, :3] - s["d_true"][tail, :3])) < 0.2


def test_engines_give_the_same_flight(runs):
    a, b = runs["inprocess"], runs["udp"]
    assert a.metrics["truth"] == b.metrics["truth"]
    for k in ("p", "command", "d_hat", "d_true"):
        np.testing.assert_array_equal(a.series[k], b.series[k])


def test_log_is_kept_where_asked(tmp_path):
    path = tmp_path / "f.mcap"
    r = fly(duration=0.5, engine="inprocess", log=path)
    assert r.log == str(path) and path.exists()


def test_bad_engine_is_a_value_error():
    with pytest.raises(ValueError, match="unknown engine"):
        fly(engine="warp")


def test_a_flight_without_series_records_nothing_and_has_the_same_metrics(runs):
    # series=False: no recording, no per-step data kept (flat memory, issue 14); same numbers
    r = fly(scenario="paper", duration=DURATION, seed=1, engine="inprocess", series=False)
    assert r.series == {} and r.log is None and r.metrics["log"] is None
    a = runs["inprocess"].metrics
    for k in ("metrics_source", "truth", "truth_settled", "estimate", "attitude_raw", "metrics", "steady", "steps"):
        assert r.metrics[k] == a[k], k
