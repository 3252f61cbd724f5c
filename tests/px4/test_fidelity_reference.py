"""``companion fidelity`` against the recorded PX4 reference (no PX4 needed: runs in CI)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from companion.fidelity import REFERENCE, REFERENCES, side_metrics
from companion.fidelity_data import load_side

pytestmark = pytest.mark.integration
REPO = Path(__file__).resolve().parents[2]


def _cli(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "companion", "fidelity", *args], capture_output=True, text=True, check=False,
                          timeout=timeout, env=dict(os.environ, PYTHONPATH=str(REPO)))


@pytest.mark.parametrize("path", REFERENCES, ids=lambda p: p.name)
def test_reference_is_small_and_has_both_flights_with_truth(path):
    assert REFERENCES[0] == REFERENCE and len(REFERENCES) >= 5      # the default PX4 side: five flights
    assert path.stat().st_size < 3_000_000
    ref = load_side(path)
    m = side_metrics(ref)
    assert ref["meta"]["peer"] == "PX4 SIH"
    assert m["steps_source"] == "truth"                     # HIL_STATE_QUATERNION was recorded
    assert all(m["rmse"]["truth"][a] is not None for a in ("x", "y", "z", "roll", "pitch", "yaw"))
    assert all(m["steps_estimate"][a]["rise_s"] > 0 for a in ("roll", "pitch", "yaw"))
    # on truth a step may never reach 90 % (EKF2's tilt drift during it: px4_sih-5's roll step): None
    assert all(m["steps"][a]["rise_s"] is None or m["steps"][a]["rise_s"] > 0 for a in ("roll", "pitch", "yaw"))
    assert 0.2 < m["hover_thrust"] < 0.8 and m["thrust_gain"] > 5.0


def test_fidelity_against_the_recorded_reference(tmp_path):
    # WHEN our SITL flies the mission and the probe on two seeds, against the recorded PX4 side
    # given twice (two PX4 flights that happen to be the same)
    js, out = tmp_path / "fid.json", tmp_path / "figs"
    r = _cli("--scenario", "delivery", "--json", str(js), "--out", str(out), "--seeds", "2", "--seed", "7",
             "--reference", str(REFERENCE), "--reference", str(REFERENCE))
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(js.read_text())
    # THEN the PX4 side is exactly the reference's figures, ours are measured, ratios are SITL / PX4
    assert res["peer"]["rmse"] == side_metrics(load_side(REFERENCE))["rmse"]
    # and our side is the median of seeds 7 and 8, each inside its min–max, which the two seeds open
    assert res["runs"] == {"peer": 2, "sitl_seeds": [7, 8]}
    assert res["gains"] == "delivery"              # the scenario's, as the reference (no --gains)
    lo, hi = res["spread"]["sitl"]["rmse.truth.x"]
    assert lo < hi and res["sitl"]["rmse"]["truth"]["x"] == pytest.approx((lo + hi) / 2)
    assert res["spread"]["peer"]["rmse.truth.x"] == [res["peer"]["rmse"]["truth"]["x"]] * 2
    assert "spread over flights (min – max" in r.stdout
    s, p, ratio = res["sitl"], res["peer"], res["ratio"]
    assert s["steps_source"] == "truth" and s["rmse"]["truth"]["x"] is not None
    for k in ("x", "y", "z", "roll_rise", "pitch_rise", "yaw_rise", "roll_latency", "hover_thrust", "thrust_gain"):
        assert ratio[k] is not None and math.isfinite(ratio[k]), k
    assert ratio["x"] == pytest.approx(s["rmse"]["truth"]["x"] / p["rmse"]["truth"]["x"])
    assert ratio["roll_rise"] == pytest.approx(s["steps"]["roll"]["rise_s"] / p["steps"]["roll"]["rise_s"])
    assert {Path(f).name for f in res["figures"]} == {"fidelity_spiral_errors.png", "fidelity_steps.png",
                                                      "fidelity_thrust_map.png"}
    assert "spiral RMSE vs reference, truth" in r.stdout
    # and the same step figures on the FC's estimate, side by side (free of the estimator's tilt drift)
    est = res["ratio_steps_estimate"]
    assert est["roll_rise"] == pytest.approx(s["steps_estimate"]["roll"]["rise_s"] / p["steps_estimate"]["roll"]["rise_s"])
    assert "attitude steps, estimate" in r.stdout


def test_bad_reference_is_a_one_line_error(tmp_path):
    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"nothing")
    r = _cli("--reference", str(bad), "--scenario", "delivery", timeout=120)
    assert r.returncode == 1
    assert r.stderr.startswith("companion fidelity:") and "Traceback" not in r.stderr


def test_gains_other_than_the_references_are_refused_in_one_line():
    # the bundled references were flown with the scenario's gains: comparing other gains against
    # them would compare two controllers, so only a live PX4 side may fly them
    r = _cli("--gains", "paper", timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip() == ("companion fidelity: the reference was flown with gains delivery, not paper: "
                                "fly PX4 live (--peer px4) with these gains")


def test_gains_reach_both_sides_companion_command_line(tmp_path):
    from companion.fidelity import _fly_cmd
    cmd = _fly_cmd("px4_sih", tmp_path / "a.mcap", tmp_path / "a.json", "udpin:127.0.0.1:1", True, "px4_sih")
    assert cmd[cmd.index("--gains") + 1] == "px4_sih" and "--realtime" in cmd
