"""The fidelity figures on signals whose answers are known (pure, no processes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.fidelity_data import load_side, ned_from_geodetic, save_side
from companion.fidelity_metrics import probe_metrics, spiral_rmse, step_response


def _first_order(t, t0, delay, tau, amp):
    s = np.clip(t - t0 - delay, 0.0, None)
    return amp * (1.0 - np.exp(-s / tau)) * (t >= t0 + delay)


def test_step_response_of_a_delayed_first_order_lag():
    # GIVEN a 0.2 rad step answered after 30 ms by a 50 ms first-order lag, sampled at 1 kHz
    t = np.arange(0.0, 2.0, 0.001)
    y = _first_order(t, 0.5, 0.03, 0.05, 0.2)
    # WHEN measured
    m = step_response(t, y, 0.5, 1.5, 0.2)
    # THEN rise 10→90 % is τ·ln 9, latency is the delay + τ·ln(1/0.95), no overshoot
    assert m["rise_s"] == pytest.approx(0.05 * math.log(9.0), abs=2e-3)
    assert m["latency_s"] == pytest.approx(0.03 + 0.05 * math.log(1 / 0.95), abs=2e-3)
    assert m["overshoot"] == pytest.approx(0.0, abs=1e-9)
    assert m["settling_s"] == pytest.approx(0.03 + 0.05 * math.log(20.0), abs=2e-3)


def test_step_response_overshoot_of_an_underdamped_second_order():
    # ζ = 0.5: overshoot exp(-πζ/√(1-ζ²)) = 16.3 %
    t = np.arange(0.0, 5.0, 0.001)
    wn, z = 10.0, 0.5
    wd = wn * math.sqrt(1 - z * z)
    s = np.clip(t - 1.0, 0.0, None)
    y = -0.1 * (1 - np.exp(-z * wn * s) * (np.cos(wd * s) + z / math.sqrt(1 - z * z) * np.sin(wd * s)))
    m = step_response(t, y, 1.0, 4.0, -0.1)
    assert m["overshoot"] == pytest.approx(math.exp(-math.pi * z / math.sqrt(1 - z * z)), abs=2e-3)


def _probe(thrust_gain=20.0, hover=0.5):
    """A synthetic probe: a roll step answered in 0.1 s, thrust steps giving gain·Δ m/s² up."""
    t = np.arange(0.0, 20.0, 0.01)
    events = [{"name": "roll_step", "axis": "roll", "t0": 8.0, "t1": 9.0, "amp": 0.1},
              {"name": "thrust_0", "axis": "thrust", "t0": 12.0, "t1": 12.5, "amp": 0.1},
              {"name": "thrust_1", "axis": "thrust", "t0": 15.0, "t1": 15.5, "amp": -0.1}]
    eul = np.zeros((len(t), 3))
    eul[:, 0] = _first_order(t, 8.0, 0.0, 0.05, 0.1) * (t < 9.0)
    vz = np.zeros(len(t))
    for e in events[1:]:
        sel = (t >= e["t0"]) & (t < e["t1"])
        vz[sel] = -thrust_gain * e["amp"] * (t[sel] - e["t0"])     # NED: up is −z
    thrust = np.full(len(t), hover)
    cmd = np.zeros((len(t), 3))
    cmd[(t >= 8.0) & (t < 9.0), 0] = 0.1
    return {"t": t, "phase": ["x"] * len(t), "p": np.zeros((len(t), 3)), "v": np.column_stack([0 * t, 0 * t, vz]),
            "euler": eul, "euler_true": eul, "cmd": cmd, "thrust": thrust}, events


def test_probe_metrics_hover_thrust_and_thrust_gain():
    probe, events = _probe(thrust_gain=18.0, hover=0.47)
    m = probe_metrics(probe, events)
    assert m["hover_thrust"] == pytest.approx(0.47)
    assert m["thrust_map"]["thrust_gain"] == pytest.approx(18.0, rel=1e-6)
    assert m["roll"]["rise_s"] == pytest.approx(0.05 * math.log(9.0), abs=0.01)


def test_spiral_rmse_per_axis_and_yaw_wrap():
    n = 1000
    sp = {"t": np.arange(n) * 0.01, "p_d": np.zeros((n, 3)), "euler_d": np.tile([0.0, 0.0, math.pi - 0.01], (n, 1))}
    sp["p"] = np.column_stack([np.full(n, 0.03), np.where(np.arange(n) % 2, 0.04, -0.04), np.zeros(n)])
    sp["euler"] = np.tile([0.0, 0.0, -math.pi + 0.01], (n, 1))       # 0.02 rad across the ±π cut
    sp["p_true"], sp["euler_true"] = np.full((n, 3), np.nan), sp["euler"]
    r = spiral_rmse(sp, truth=False)
    assert (r["x"], r["y"], r["z"]) == pytest.approx((0.03, 0.04, 0.0))
    assert r["yaw"] == pytest.approx(0.02, abs=1e-9)
    assert spiral_rmse(sp, truth=True) == {}


def test_ned_from_geodetic_one_arcsecond():
    lat0, lon0 = 47.397742, 8.545594
    ned = ned_from_geodetic(np.array([lat0 + 1 / 3600]), np.array([lon0 + 1 / 3600]), np.array([490.0]),
                            (lat0, lon0, 488.0))
    assert ned[0] == pytest.approx([30.887, 30.887 * math.cos(math.radians(lat0)), -2.0], abs=1e-3)


def test_side_round_trips_through_mcap(tmp_path):
    probe, events = _probe()
    n = 50
    spiral = {k: np.random.default_rng(1).normal(size=(n, 3)) for k in ("p", "p_d", "euler", "euler_d", "p_true",
                                                                           "euler_true")}
    spiral["t"] = np.arange(n) * 0.01
    spiral["p_true"][3] = np.nan
    path = save_side(tmp_path / "ref.mcap", {"spiral": spiral, "probe": probe, "events": events, "meta": {"a": 1}})
    back = load_side(path)
    assert back["events"] == events and back["meta"] == {"a": 1}
    np.testing.assert_allclose(back["spiral"]["p"], spiral["p"])
    assert np.isnan(back["spiral"]["p_true"][3]).all()
    np.testing.assert_allclose(back["probe"]["v"], probe["v"])
