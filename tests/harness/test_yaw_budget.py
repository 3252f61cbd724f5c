"""harness.yaw_budget: the post-release yaw load of a plant draw, against a hand calculation."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from harness.sweep import UNCERTAIN, scenario_with
from harness.yaw_budget import LOAD_BINS, format_table, load_table, yaw_load
from mavlink_defs.scenario import load_scenario

NOMINAL = {k: 1.0 for k in UNCERTAIN} | {"disturbance_phase_s": 0.0, "noise_seed": 1}


def _draw(**kw) -> dict:
    return NOMINAL | kw


def _by_hand(d: dict) -> float:
    """Vehicle file (delivery): 2.0 kg with 0.5 kg payload, J_z 0.040, b/k = 1.14e-7 / 9.56e-6; Remark 10:
    δb_z = 1.8 rad/s² × J_z (mean), δa_z = 2.1 N up."""
    w_after = (2.0 - 0.5) * d["mass"] * 9.80665 - 2.1
    return 1.8 * 0.040 * d["inertia"] / (1.14e-7 * d["b_torque"] / (9.56e-6 * d["k_thrust"]) * w_after)


@pytest.mark.parametrize("d", [_draw(), _draw(mass=0.85, k_thrust=1.15, b_torque=0.9, inertia=1.1),
                               _draw(mass=1.2, k_thrust=0.8, b_torque=1.2, inertia=0.8)])
def test_yaw_load_matches_the_hand_calculation(d):
    assert yaw_load(scenario_with("delivery", d)) == pytest.approx(_by_hand(d), rel=1e-9)


def test_a_light_strong_draw_has_less_yaw_margin():
    assert yaw_load(scenario_with("delivery", _draw(mass=0.85, k_thrust=1.15))) > 0.6 > \
        yaw_load(scenario_with("delivery", _draw()))


def test_no_disturbance_no_yaw_load():
    sc = scenario_with("delivery", _draw())
    sitl = json.loads(json.dumps(sc.sitl))
    sitl["disturbance"]["enabled"] = False
    assert yaw_load(dataclasses.replace(sc, sitl=sitl)) == 0.0


def test_load_table_counts_crashes_per_bin():
    light = _draw(mass=0.85, k_thrust=1.15)                  # load ≈ 0.67
    entries = [{"run": 0, "controller": "a", "draw": _draw(), "crashed": False},
               {"run": 0, "controller": "b", "draw": _draw(), "crashed": True},
               {"run": 1, "controller": "a", "draw": light, "crashed": True},
               {"run": 1, "controller": "b", "draw": light, "crashed": True}]
    t = load_table(entries, "delivery")
    lo_bin = next(i for i, (lo, hi) in enumerate(zip(LOAD_BINS, LOAD_BINS[1:])) if lo <= _by_hand(_draw()) < hi)
    hi_bin = next(i for i, (lo, hi) in enumerate(zip(LOAD_BINS, LOAD_BINS[1:])) if lo <= _by_hand(light) < hi)
    assert lo_bin != hi_bin
    assert t["a"][lo_bin] == [0, 1] and t["a"][hi_bin] == [1, 1]
    assert t["b"][lo_bin] == [1, 1] and t["b"][hi_bin] == [1, 1]
    assert sum(m for _, m in t["a"]) == 2
    lines = format_table(t)
    assert len(lines) == 3 and "1/1" in lines[1] and math.isfinite(t["bins"][0][1])


def test_the_filed_delivery_scenario_has_margin():
    assert 0.3 < yaw_load(load_scenario("delivery")) < 0.5
