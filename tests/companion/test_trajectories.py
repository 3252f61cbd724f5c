"""Spiral and mission trajectories: formulas, derivatives, phases, smooth joins."""

import numpy as np
import pytest

from companion.config import TrajectoryConfig
from companion.trajectories import Mission, Spiral, Trajectory, make_trajectory


def _fd(traj, t, h=1e-5):
    a, b = traj.sample(t - h), traj.sample(t + h)
    return (b.p - a.p) / (2 * h), (b.v - a.v) / (2 * h)


def test_spiral_is_the_papers():
    s = Spiral(1.0, 0.2, 0.4, (0.0, 0.0, 0.0), 0.0, 30.0)
    for t in (0.0, 3.3, 17.0):
        r = s.sample(t)
        assert r.p == pytest.approx([np.cos(0.2 * t), np.sin(0.2 * t), 0.4 * t])
        dv, da = _fd(s, t + 1e-3)
        assert s.sample(t + 1e-3).v == pytest.approx(dv, abs=1e-6)
        assert s.sample(t + 1e-3).a == pytest.approx(da, abs=1e-6)
    assert s.phase(29.9) == "spiral" and s.phase(30.0) == "done"
    assert isinstance(s, Trajectory)


def test_mission_phases_events_and_smooth_joins():
    cfg = TrajectoryConfig(kind="mission", radius=1.0, omega=0.2, climb_rate=0.1, takeoff_altitude=2.0,
                           takeoff_time_s=5.0, land_time_s=8.0, payload_release_s=15.0)
    pad = np.array([0.3, -0.2, 0.0])
    m = make_trajectory(cfg, pad, 30.0)
    assert isinstance(m, Mission)
    assert [m.phase(t) for t in (0.0, 4.9, 5.1, 34.9, 35.1, 42.9, 43.1)] == \
        ["takeoff", "takeoff", "spiral", "spiral", "land", "land", "done"]
    names = [n for _, n in m.events]
    assert names == ["takeoff", "spiral", "payload_release", "land", "done"]
    assert dict((n, t) for t, n in m.events)["payload_release"] == pytest.approx(20.0)
    assert m.sample(0.0).p == pytest.approx(pad)
    assert m.sample(50.0).p == pytest.approx(pad) and m.sample(50.0).v == pytest.approx(0.0)
    assert m.sample(5.0).p == pytest.approx(pad + np.array([1.0, 0.0, 2.0]))
    for tj in (5.0, 35.0):                  # C² at the joins: p, v, a continuous
        a, b = m.sample(tj - 1e-7), m.sample(tj + 1e-7)
        assert a.p == pytest.approx(b.p, abs=1e-5)
        assert a.v == pytest.approx(b.v, abs=1e-5)
        assert a.a == pytest.approx(b.a, abs=1e-4)
    # vertical first: no horizontal motion in the first 40 % of the takeoff
    assert m.sample(1.9).p[:2] == pytest.approx(pad[:2])
    assert m.sample(1.9).p[2] > 0.0


def test_unknown_kind_rejected():
    class C:
        kind = "loop"
    with pytest.raises(ValueError):
        make_trajectory(C(), (0, 0, 0))
