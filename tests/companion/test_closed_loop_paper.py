"""Paper scenario closed loop on the reference eq. 1 plant (harness.refplant): the acceptance numbers."""

import numpy as np
import pytest

from harness.inprocess import fly_inprocess


@pytest.fixture(scope="module")
def paper_run():
    return fly_inprocess("paper", "hgdo-nn-afsmc", "actuator", duration=30.0, plant="reference")


def test_paper_acceptance_mean_errors(paper_run):
    r = paper_run
    assert not r.crashed and r.completed
    m = r.metrics.axes
    for a in ("x", "y", "z"):
        assert m[a].mae < 0.03              # acceptance: < 0.03 m mean absolute position error
    for a in ("roll", "pitch", "yaw"):
        assert m[a].mae < 0.02              # acceptance: < 0.02 rad mean absolute attitude error


def test_paper_hgdo_estimates_the_disturbance(paper_run):
    # d1 = δa/m of Remark 10 (drag is small): the HGDO RMSE over the spiral stays well below |d1| ≈ 1 m/s²
    assert paper_run.metrics.hgdo_rmse["d1"] < 0.05
