"""Checks of a delivery mission over UDP (companion fly + bundled SITL, lockstep, seed 1): measured bounds.

Collected by test_delivery_actuator.py and test_delivery_attitude.py, which give the ``delivery``
fixture (one flight per module, so each mode can be run alone).

Bounds: tests/data/acceptance_bounds.toml, written by ``python -m harness.acceptance --measure``.
The lower bounds make the plant visible: without disturbance, wind, motor lag or battery sag the
flight is too good, the observer sees too little or the pack does not sag.
"""

from __future__ import annotations

import pytest

from harness.acceptance import recording_cross_check

__all__ = [
    "test_delivery_mission_completes",
    "test_delivery_observer_and_plant_visible",
    "test_delivery_truth_errors_within_measured_bounds",
    "test_delivery_truth_metrics_agree_with_the_recording",
]


def test_delivery_mission_completes(delivery):
    r = delivery.result
    assert r["completed"], r.get("reason")
    assert r["mode"] == delivery.flight.mode


def test_delivery_truth_errors_within_measured_bounds(delivery):
    bad = delivery.outside("truth.", "steady.")
    assert not bad, "\n".join(bad)


def test_delivery_observer_and_plant_visible(delivery):
    # d̂1 per axis (disturbance, wind, model mismatch), its mean beyond δa/m (the wind's drag),
    # β̂1 (eq. 35), battery sag and resistance under load
    assert delivery.got["beta_hat1.min"] >= 0.0
    bad = delivery.outside("dhat1.", "dhat1_resid.", "beta_hat1.", "battery.")
    assert not bad, "\n".join(bad)


def test_delivery_truth_metrics_agree_with_the_recording(delivery):
    f = delivery
    if not f.result.get("truth"):
        pytest.skip("the result has no 'truth' block yet (shared contract, h/truthmetrics)")
    assert f.result.get("metrics_source") == "truth"
    assert not recording_cross_check(f.result, f.log)
