"""Metrics (DESIGN §8) on known arrays."""

import json

import numpy as np
import pytest

from companion.metrics import AXES, axis_stats, compute_metrics, format_table, overshoot, settling_time


def test_axis_stats_known_values():
    s = axis_stats([0.1, -0.3, 0.2])
    assert s.mae == pytest.approx(0.2) and s.max == pytest.approx(0.3)
    assert s.mean == pytest.approx(0.0) and s.rmse == pytest.approx(np.sqrt(0.14 / 3))


def test_settling_and_overshoot():
    t = np.linspace(0, 10, 1001)
    e = 0.5 * np.exp(-t) * np.cos(3 * t)
    ts = settling_time(t, e, 0.02)
    assert 2.0 < ts < 3.5 and np.all(np.abs(e[t >= ts]) <= 0.02)
    assert overshoot(e) == pytest.approx(-np.min(e), rel=1e-9)
    assert np.isnan(settling_time(t, np.ones_like(t), 0.02))


def test_compute_metrics_and_json():
    t = np.linspace(0, 10, 501)
    pd = np.zeros((501, 3))
    p = pd + np.array([0.01, -0.02, 0.03])
    eu_d = np.zeros((501, 3))
    eu = eu_d + np.array([0.0, 0.0, 2 * np.pi - 0.01])       # yaw error wraps to −0.01
    u = np.ones((501, 4))
    m = compute_metrics(t, p, pd, eu, eu_d, u=u, saturated=t > 5, window=(2.0, 8.0),
                        d_hat={"d1": np.zeros((501, 3))}, d_true={"d1": np.ones((501, 3))})
    assert m.axes["x"].mae == pytest.approx(0.01) and m.axes["y"].mean == pytest.approx(-0.02)
    assert m.axes["yaw"].mean == pytest.approx(-0.01)
    assert m.window_axes["z"].rmse == pytest.approx(0.03)
    assert m.effort == pytest.approx(4 * 10.02, rel=1e-3)    # ∫‖u‖² dt with ‖u‖² = 4
    assert m.total_variation == 0.0
    assert m.pct_saturated == pytest.approx(100 * np.mean(t > 5))
    assert m.hgdo_rmse["d1"] == pytest.approx(1.0)
    js = json.loads(json.dumps(m.to_json()))
    for a in AXES:
        assert set(js[a]) == {"mae", "rmse", "max", "mean"}
    txt = format_table({"hgdo-nn-afsmc": m}, {"hgdo-nn-afsmc": {a: 0.0 for a in AXES}})
    assert all(a in txt for a in AXES) and "paper" in txt
