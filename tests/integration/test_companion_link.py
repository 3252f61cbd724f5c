"""The companion's link behaviour against a real SITL process (issue 3 "Link", "Bad input")."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavlink_defs.recording.reader import validate
from tests.integration.procs import wait_gone
from tests.integration.test_recording_flights import _wait_stderr

pytestmark = pytest.mark.integration

DATA = Path(__file__).resolve().parents[1] / "data"


def test_arming_refused_is_a_one_line_error_naming_command_and_result(tmp_path):
    out = tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", str(DATA / "empty_battery.toml"),
                        "--quiet", "--log", "none", "--json", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "MAV_CMD_COMPONENT_ARM_DISARM" in lines[0] and "MAV_RESULT_" in lines[0], lines[0]
    assert not out.exists()


def test_autopilot_killed_mid_flight_stops_the_companion_within_1s(tmp_path):
    from mavlink_defs.proc import free_udp_port
    port = free_udp_port()
    log = tmp_path / "lost.mcap"
    comp = subprocess.Popen([sys.executable, "-m", "companion", "fly", "--scenario", "delivery", "--realtime",
                             "--connect", f"udpin:127.0.0.1:{port}", "--log", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", "delivery", "--realtime",
                             "--link", f"udpout:127.0.0.1:{port}", "--gcs", "none"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_stderr(comp, "|e_p|", 60)       # flying
        sitl.send_signal(signal.SIGKILL)
        wall, starved = wait_gone(comp.pid, 20.0, "the companion after its autopilot was killed")
        rc = comp.wait()
        err = comp.stderr.read().decode()
    finally:
        for p in (comp, sitl):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert rc != 0
    assert "state stream stopped" in err, err[-500:]
    # it stops (setpoints stopped) within 1 s of its last state, on its own clock: 0.5 s without a
    # state (real time), then the error
    gap = float(re.search(r"state stream stopped: no state for ([0-9.]+) s", err).group(1))
    assert gap < 0.5 + 0.5, err[-500:]
    # then the recording is finished and the process exits: 0.35-0.4 s of the companion's own time
    # at load average 7-8 on 2 cores, where its waits for a CPU (excluded) added 0.2-1.7 s of wall
    # time (2.3 s at load 17)
    assert wall - starved < 0.5 + 1.0, (wall, starved)
    validate(log)                              # and its recording is finished


def test_delivery_mission_attitude_mode_completes_and_tracks(tmp_path):
    out = tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "delivery", "--mode", "attitude",
                        "--quiet", "--log", "none", "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    r = json.loads(out.read_text())
    assert r["completed"] and r["mode"] == "attitude" and r["phase_metrics"] == "spiral"
    rmse = math.sqrt(sum(r["metrics"][a]["rmse"] ** 2 for a in "xyz"))
    # issue 3's goal is 5 cm of true error; this is against the FC's noisy estimate (1.5 cm σ per axis)
    assert rmse < 0.05, r["metrics"]


def test_command_without_ack_is_retried_then_fails_naming_the_command(tmp_path):
    """A fake autopilot that only sends heartbeats: the first command times out after retries."""
    import threading
    from mavlink_defs.mav import connect, mav
    from mavlink_defs.proc import free_udp_port
    port = free_udp_port()
    stop = threading.Event()
    seen_cmds = []

    def fake_autopilot():
        c = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        while not stop.is_set():
            c.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_STANDBY)
            end = time.monotonic() + 0.2
            while time.monotonic() < end:
                m = c.recv_match(type="COMMAND_LONG", blocking=True, timeout=0.05)
                if m is not None:
                    seen_cmds.append((m.command, m.confirmation))
        c.close()

    th = threading.Thread(target=fake_autopilot, daemon=True)
    th.start()
    try:
        p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "paper", "--quiet",
                            "--connect", f"udpin:127.0.0.1:{port}", "--log", "none"],
                           capture_output=True, text=True, timeout=60)
    finally:
        stop.set()
        th.join(timeout=5)
    assert p.returncode != 0
    assert "MAV_CMD_SET_MESSAGE_INTERVAL" in p.stderr and "no COMMAND_ACK after 4 attempts" in p.stderr, p.stderr
    # retried with an increasing confirmation field, as the MAVLink command protocol asks
    confs = [cf for cmd, cf in seen_cmds if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert confs[:4] == [0, 1, 2, 3], seen_cmds
