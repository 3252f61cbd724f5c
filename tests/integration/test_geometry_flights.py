"""The delivery mission on other airframes (issue 12 item 3), `companion fly` over loopback UDP in
lockstep: the x quad and the hexacopter in both modes, telemetry that follows the rotor count, and
the motor-failure event on six rotors. The spiral is shortened with --duration."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mavlink_defs.mav import mav
from mavlink_defs.recording.reader import iter_json

pytestmark = pytest.mark.integration

SPIRAL_S = "6"      # s of spiral: enough to take off, fly, release nothing yet and land


def _fly(tmp_path, scenario, mode, log=True):
    out = tmp_path / f"{scenario}-{mode}.json"
    mcap = tmp_path / f"{scenario}-{mode}.mcap"
    cmd = [sys.executable, "-m", "companion", "fly", "--scenario", scenario, "--mode", mode, "--quiet",
           "--duration", SPIRAL_S, "--json", str(out), "--log", str(mcap) if log else "none"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.exists(), f"no result: rc={p.returncode}\n{p.stdout}\n{p.stderr}"
    return p, json.loads(out.read_text()), mcap


# (delivery_hex, attitude) is flown, with its recording, by the six-ESC test below
@pytest.mark.parametrize(("scenario", "mode"), [("delivery_x", "actuator"), ("delivery_x", "attitude"),
                                                ("delivery_hex", "actuator")])
def test_delivery_mission_completes_on_x_quad_and_hexacopter(tmp_path, scenario, mode):
    # GIVEN the delivery mission on another airframe  WHEN flown over UDP  THEN it completes and tracks
    p, r, _ = _fly(tmp_path, scenario, mode, log=False)
    assert p.returncode == 0 and r["completed"], p.stdout + p.stderr
    for ax in ("x", "y", "z"):
        assert r["metrics"][ax]["rmse"] < 0.1, (ax, r["metrics"][ax])


def test_hexacopter_recording_shows_six_esc_channels_and_hexarotor(tmp_path):
    p, r, mcap = _fly(tmp_path, "delivery_hex", "attitude")
    assert p.returncode == 0 and r["completed"], p.stdout + p.stderr
    for ax in ("x", "y", "z"):
        assert r["metrics"][ax]["rmse"] < 0.1, (ax, r["metrics"][ax])
    esc = [d for _, _, d in iter_json(mcap, "/mavlink/sitl/ESC_STATUS")]
    assert {d["index"] for d in esc} == {0, 4}                       # PX4: one message per four ESCs
    flying = [d for d in esc if d["index"] == 4 and d["rpm"][0] > 1000]
    assert flying, "ESC 5 never reported spinning"
    assert all(d["rpm"][2] == 0 and d["rpm"][3] == 0 for d in esc if d["index"] == 4)   # 6 ESCs, not 8
    rpm = {}
    for d in esc:
        for i, x in enumerate(d["rpm"]):
            if d["index"] + i < 6 and x > 1000:
                rpm[d["index"] + i] = True
    assert sorted(rpm) == [0, 1, 2, 3, 4, 5]                         # all six channels carried speed
    servo = [d for _, _, d in iter_json(mcap, "/mavlink/sitl/SERVO_OUTPUT_RAW")]
    assert any(all(d[f"servo{i}_raw"] > 1100 for i in range(1, 7)) and d["servo7_raw"] == 0 for d in servo)
    hb = [d for _, _, d in iter_json(mcap, "/mavlink/sitl/HEARTBEAT")
          if d["autopilot"] == mav.MAV_AUTOPILOT_PX4]
    assert hb and all(d["type"] == mav.MAV_TYPE_HEXAROTOR for d in hb)
    truth = [d for _, _, d in iter_json(mcap, "/sitl/truth")]
    assert len(truth[-1]["rotor_omega"]) == 6


def test_motor_failure_event_on_the_hexacopter(tmp_path):
    # GIVEN rotor 1 of six fails at t = 14 s  THEN  the truth shows it stopped and the other five spinning
    log, out = tmp_path / "mf.mcap", tmp_path / "r.json"
    subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "delivery_hex_motor_failure",
                    "--mode", "attitude", "--quiet", "--duration", "12", "--log", str(log),
                    "--json", str(out)],
                   capture_output=True, text=True, timeout=600)
    assert out.exists()
    omega = [(t * 1e-9, d["rotor_omega"]) for t, _, d in iter_json(log, "/sitl/truth")]
    assert any(w[0] > 300 for t, w in omega if 6 < t < 14), "rotor 1 was spinning before the failure"
    after = [w for t, w in omega if 14.01 <= t < 16.0]
    assert after and all(w[0] == 0.0 for w in after)
    assert all(min(w[1:]) > 100.0 for w in after)                      # the other five still carry it
