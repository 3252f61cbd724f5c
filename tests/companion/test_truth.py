"""Truth metrics on known arrays: truth interpolation, first settling, windows, truth vs estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.flight_metrics import StepSeries, evaluate, summarize, tracked_attitude
from companion.metrics import WindowNotCovered, check_window, compute_metrics, first_settling
from companion.truth import TruthNotCovered, truth_from_records
from companion.types import AttitudeCommand, WrenchCommand
from mavlink_defs.frames import euler_from_quat, quat_from_euler


def _record(t_s, p_enu, yaw_enu=0.0, v_enu=(0.0, 0.0, 0.0), yaw_rate=0.0):
    """A /sitl/truth-like dict (NED/FRD) for an ENU position and ENU yaw, level attitude."""
    yaw_ned = math.pi / 2 - yaw_enu
    q = quat_from_euler((0.0, 0.0, yaw_ned))
    e, n, u = p_enu
    ve, vn, vu = v_enu
    return (round(t_s * 1e9), {"p_ned": [n, e, -u], "v_ned": [vn, ve, -vu], "q": list(q),
                               "omega_frd": [0.0, 0.0, -yaw_rate]})


def test_truth_is_exact_on_samples_and_follows_motion_between_them():
    # constant velocity (1, 2, 0.5) m/s and yaw rate 0.5 rad/s: Hermite with the derivatives is exact
    # for the position and within 1e-6 rad for the yaw between samples 20 ms apart
    v = np.array([1.0, 2.0, 0.5])
    recs = [_record(k * 0.02, v * k * 0.02, 0.5 * k * 0.02, v, 0.5) for k in range(6)]
    tr = truth_from_records(recs)
    t_us = np.array([0, 20_000, 27_000, 50_000, 100_000])
    p, eu = tr.at(t_us)
    assert np.allclose(p, v * t_us[:, None] * 1e-6, atol=1e-12)
    assert np.allclose(eu[:, 2], 0.5 * t_us * 1e-6, atol=1e-6)
    assert np.allclose(eu[:, :2], 0.0, atol=1e-12)


def test_truth_handles_the_quaternion_double_cover_and_refuses_to_extrapolate():
    a, b = _record(0.0, (0, 0, 0), 0.1), _record(0.02, (0, 0, 0), 0.3)
    b[1]["q"] = [-x for x in b[1]["q"]]                    # the same attitude, the other sign
    tr = truth_from_records([a, b])
    _, eu = tr.at([10_000])
    assert abs(eu[0, 2] - 0.2) < 0.01                      # half-way, not a trip through the long way
    with pytest.raises(TruthNotCovered, match="covers"):
        tr.at([30_000])


def test_first_settling_needs_one_second_inside_the_band():
    t = np.arange(0.0, 5.0, 0.01)
    e = np.zeros((t.size, 3))
    e[:, 0] = 0.3 * np.exp(-2.0 * t)                       # inside 2 cm from ln(15)/2 = 1.354 s
    e[(t > 2.0) & (t < 2.2), 1] = 0.05                     # a 0.2 s excursion: settled only after it
    assert first_settling(t, e) == pytest.approx(2.2, abs=0.011)
    assert math.isnan(first_settling(t, e + 0.03))          # never inside
    assert math.isnan(first_settling(t[:50], np.zeros((50, 3))))   # a 0.5 s flight cannot show 1 s inside


def test_window_the_flight_does_not_cover_is_an_error_not_a_one_sample_statistic():
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    with pytest.raises(WindowNotCovered, match=r"window \[10, 30\] s is not covered by the flight's \[0.00, 10.00\] s"):
        check_window(t, (10.0, 30.0))
    check_window(t, (2.0, 10.0))                          # covered (one period of slack at the end)
    z = np.zeros((t.size, 3))
    m = compute_metrics(t, z + 0.01, z, z, z, window=(10.0, 30.0))
    assert not m.window_covered and math.isnan(m.window_axes["x"].rmse)   # t = 10 s alone is not used
    assert m.to_json()["window"]["covered"] is False
    with pytest.raises(WindowNotCovered):
        compute_metrics(t, z, z, z, z, window=(10.0, 30.0), require_window=True)


def _series(n=601, noise=0.02, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    t_us = np.round(t * 1e6).astype(np.int64)
    p_d = np.stack([np.cos(0.2 * t), np.sin(0.2 * t), 0.1 * t], axis=1)
    p_true = p_d + [0.005, -0.004, 0.002]
    z = np.zeros((n, 3))
    s = StepSeries(t=t, t_us=t_us, phase=np.array(["spiral"] * n), p_d=p_d,
                   p_est=p_true + noise * rng.standard_normal((n, 3)), euler_est=z.copy(), euler_cmd=z.copy(),
                   euler_raw=z + [0.01, 0.0, 0.0], u=np.zeros((n, 4)))
    recs = [_record(tt, pp, 0.0, (-0.2 * math.sin(0.2 * tt), 0.2 * math.cos(0.2 * tt), 0.1))
            for tt, pp in zip(t[::2], p_true[::2])]
    return s, truth_from_records(recs)


def test_truth_metrics_come_from_truth_and_the_estimate_stands_beside_them():
    s, tr = _series()
    c = evaluate(s, tr, np.ones(len(s.t), bool)).contract
    assert c["metrics_source"] == "truth"
    assert c["truth"]["x"]["mean"] == pytest.approx(0.005, abs=1e-6)      # the true offset, not the noise
    assert c["truth"]["y"]["rmse"] == pytest.approx(0.004, abs=1e-6)
    assert c["estimate"]["x"]["rmse"] > 3 * c["truth"]["x"]["rmse"]        # 2 cm noise on the estimate
    assert c["settled_from_s"] == 0.0 and c["truth_settled"]["z"]["rmse"] == pytest.approx(0.002, abs=1e-6)
    assert c["attitude_raw"]["roll"]["mean"] == pytest.approx(-0.01)
    c0 = evaluate(s, None, np.ones(len(s.t), bool)).contract             # a foreign autopilot: no truth
    assert c0["metrics_source"] == "estimate" and c0["truth"] is None and c0["estimate"] == c["estimate"]


def test_summary_metrics_are_the_truth_and_a_short_flight_reports_its_window_as_not_covered():
    s, tr = _series()
    sm = summarize(s, tr, (2.0, 30.0))
    assert sm.metrics == {a: {k: sm.contract["truth"][a][k] for k in ("mae", "rmse", "max", "mean")}
                          for a in sm.metrics}
    assert sm.steady == {} and "not covered" in sm.extra["steady_window_note"]
    assert summarize(s, tr, (1.0, 5.0)).steady["x"]["mae"] == pytest.approx(0.005, abs=1e-6)


def test_tracked_attitude_is_the_filtered_command_or_the_setpoint():
    ix = {"euler_d": np.array([0.1, 0.2, 0.3]), "euler_d_filt": np.array([0.05, 0.1, 0.3])}
    assert np.array_equal(tracked_attitude("actuator", WrenchCommand(1.0, np.zeros(3)), ix), ix["euler_d_filt"])
    q = quat_from_euler((0.02, -0.03, 1.0))
    assert np.allclose(tracked_attitude("attitude", AttitudeCommand(q, 1.0), ix), euler_from_quat(q))
