"""Motor failure as a scenario event (issue 6): the rotor stops at the set time; the flight says so."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mavlink_defs.recording.reader import iter_json

pytestmark = pytest.mark.integration


def test_motor_failure_event_stops_the_rotor_and_is_reported(tmp_path):
    log, out = tmp_path / "mf.mcap", tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "delivery_motor_failure",
                        "--mode", "attitude", "--quiet", "--log", str(log), "--json", str(out)],
                       capture_output=True, text=True, timeout=600)
    r = json.loads(out.read_text())
    # GIVEN rotor 1 fails at t = 14 s  THEN  the SITL's truth shows it stopped from then on
    omega = [(t * 1e-9, d["rotor_omega"][0]) for t, _, d in iter_json(log, "/sitl/truth")]
    assert any(w > 300 for t, w in omega if 6 < t < 14), "rotor 1 was spinning before the failure"
    assert all(w == 0.0 for t, w in omega if t >= 14.01)
    # a quadrotor cannot hold its trajectory on three rotors: the flight is reported as not completed,
    # with the reason, and no process crashed
    assert p.returncode == 1 and not r["completed"], p.stdout
    assert "position error" in r["reason"]
    assert "not completed" in p.stdout
