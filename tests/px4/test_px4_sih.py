"""The companion against a real PX4 SITL (SIH): marked ``px4``, skipped unless PX4_SITL_BIN is set.

CI does not build PX4. Build it with ``tools/px4/build.sh`` and set
``PX4_SITL_BIN=<build>/bin/px4`` to run these.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tools.px4 import px4sitl

pytestmark = [pytest.mark.px4, pytest.mark.skipif(not os.environ.get("PX4_SITL_BIN"),
                                                  reason="PX4_SITL_BIN not set (no PX4 SITL build to fly)")]
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def px4():
    # own namespace when root (beside anything else); otherwise instance 0, PX4's own ports and
    # system id 1, which the companion targets
    sitl = px4sitl.Px4Sitl(os.environ["PX4_SITL_BIN"], netns=px4sitl.netns_available(),
                           instance=0, params=dict(px4sitl.DELIVERY_SIH_PARAMS))
    sitl.start()
    try:
        px4sitl.prepare(sitl)
        yield sitl
    finally:
        sitl.stop()


def test_parameters_read_back_and_stop_leaves_no_process(px4):
    conn = px4.connect()
    try:
        assert px4sitl.set_param(px4, conn, "SIH_MASS", 2.0) == pytest.approx(2.0)
        with pytest.raises(px4sitl.Px4Error, match="no read-back"):
            px4sitl.set_param(px4, conn, "NO_SUCH_PARAM", 1.0, timeout_s=1.5)
    finally:
        conn.close()
    pid, ns = px4.proc.pid, px4.ns_name
    px4.stop()
    assert not Path(f"/proc/{pid}").exists() or Path(f"/proc/{pid}/status").read_text().find("zombie") >= 0
    if ns:
        assert ns not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout


def test_companion_flies_the_delivery_mission_on_px4_sih(px4, tmp_path):
    # GIVEN PX4 SIH set to the delivery vehicle, ready to arm
    js = tmp_path / "px4.json"
    cmd = px4.wrap([sys.executable, "-m", "companion", "fly", "--scenario", "delivery", "--mode", "attitude",
                    "--connect", px4.url, "--realtime", "--log", "none", "--json", str(js), "--quiet"])
    # WHEN the companion flies its mission (arm, OFFBOARD, takeoff, spiral, land)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240, check=False,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    # THEN PX4 accepted it all, it completed, and the spiral was flown within 30 cm 3-D RMSE
    assert r.returncode == 0, r.stdout[-1500:] + r.stderr[-1500:]
    res = json.loads(js.read_text())
    assert res["completed"]
    m = res["metrics"]
    rmse3 = sum(m[a]["rmse"] ** 2 for a in ("x", "y", "z")) ** 0.5
    assert rmse3 < 0.30, m
