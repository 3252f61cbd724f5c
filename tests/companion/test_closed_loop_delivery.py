"""Delivery mission in process on the SITL plant + FC (skipped until sitl.vehicle exists)."""

import pytest

sitl_vehicle = pytest.importorskip("sitl.vehicle")
pytest.importorskip("sitl.fc")

from harness.inprocess import fly_inprocess  # noqa: E402


@pytest.mark.timeout(120)
def test_delivery_mission_completes_with_spiral_rmse_goal():
    r = fly_inprocess("delivery", "hgdo-nn-afsmc", "actuator", plant="sitl")
    assert r.completed and not r.crashed, r.reason
    assert r.spiral_rmse() < 0.05          # the brief's goal: spiral-phase 3-D RMSE ≤ 5 cm (true state)
