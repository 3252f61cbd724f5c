"""Effects the closed loop must feel, seen on the plant alone: wind pushes a hovering vehicle downwind."""

from __future__ import annotations

import numpy as np

from mavlink_defs import frames
from tests.sitl.test_vehicle import airborne, hover_norm, wstep


def _drift_enu(wind_enu, seconds: float = 2.0) -> np.ndarray:
    """ENU velocity [m/s] of the delivery vehicle after ``seconds`` at hover wrench, no disturbance."""
    v = airborne("delivery", wind={"steady_enu": list(wind_enu), "turbulence": "none"})
    c = np.array([0.0, 0.0, 0.0, hover_norm(v)])
    for _ in range(round(seconds / v.dt)):
        wstep(v, c)
    return frames.enu_from_ned(np.asarray(v.truth()["v_ned"]))


def test_steady_wind_drags_the_vehicle_downwind():
    calm = _drift_enu((0.0, 0.0, 0.0))
    windy = _drift_enu((5.0, -3.0, 0.0))
    assert abs(calm[0]) < 1e-3 and abs(calm[1]) < 1e-3
    d = windy - calm
    assert d[0] > 0.3 and d[1] < -0.1                # east and south, as the wind blows
    assert abs(d[0]) > abs(d[1])                     # more along the stronger component
