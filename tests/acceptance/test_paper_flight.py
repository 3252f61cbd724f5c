"""Paper scenario over UDP (companion fly + bundled SITL, lockstep, seed 1): measured bounds.

Bounds: tests/data/acceptance_bounds.toml, written by ``python -m harness.acceptance --measure``.
"""

from __future__ import annotations

import pytest

from harness.acceptance import recording_cross_check

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def paper(flown):
    return flown("paper")


def test_paper_flight_completes_in_actuator_mode(paper):
    r = paper.result
    assert r["completed"] and r["mode"] == "actuator", r.get("reason")
    assert r["sim_s"] >= paper.flight.duration


def test_paper_hgdo_estimates_the_true_disturbance(paper):
    # d̂1 vs δa/m of Remark 10 (RMSE), and the size of d̂1 per axis: zero without a disturbance
    bad = paper.outside("hgdo.", "dhat1.")
    assert not bad, "\n".join(bad)


def test_paper_truth_errors_within_measured_bounds(paper):
    bad = paper.outside("truth.", "steady.")
    assert not bad, "\n".join(bad)


def test_paper_nn_adaptation_follows_eq_35(paper):
    # β̂1 from β̂(0) = 0 only grows while s ≠ 0 (never negative) and reaches the measured size
    assert paper.got["beta_hat1.min"] >= 0.0
    bad = paper.outside("beta_hat1.")
    assert not bad, "\n".join(bad)


def test_paper_truth_metrics_agree_with_the_recording(paper):
    if not paper.result.get("truth"):
        pytest.skip("the result has no 'truth' block yet (shared contract, h/truthmetrics)")
    assert paper.result.get("metrics_source") == "truth"
    assert not recording_cross_check(paper.result, paper.log)
