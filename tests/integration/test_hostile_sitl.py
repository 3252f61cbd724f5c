"""The SITL against hostile or careless peers, over real processes and loopback UDP (issue 14, SITL side)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from companion.flight_launch import SITL_START_TIMEOUT_S
from mavlink_defs.mav import mav
from mavlink_defs.px4_modes import MainMode, modes_from_custom
from mavlink_defs.recording.reader import read_metadata, summary_counts
from sitl.link.endpoint import JUNK_SAMPLE_EVERY, JUNK_SAMPLE_FIRST
from tests.integration.helpers import SitlProcess
from tests.integration.procs import wait_gone
from tests.integration.test_security import IGNORE_RATES, OFFBOARD, _rejections

pytestmark = pytest.mark.integration

COMPANION_IDS = (1, mav.MAV_COMP_ID_ONBOARD_COMPUTER)


class Peer:
    """Another process's socket talking to a SITL link: a GCS (the SITL sends to it) or a stranger."""

    def __init__(self, ids=(255, 190)) -> None:
        self.sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sk.bind(("127.0.0.1", 0))
        self.sk.setblocking(False)
        self.port = self.sk.getsockname()[1]
        self.packer = mav.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.sitl: tuple[str, int] | None = None

    def recv(self, timeout: float) -> list:
        out = []
        end = time.monotonic() + timeout
        while True:
            try:
                data, self.sitl = self.sk.recvfrom(65535)
            except BlockingIOError:
                if time.monotonic() >= end:
                    return out
                time.sleep(0.002)
                continue
            out += [m for m in (self.parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]

    def send(self, msg, packer=None) -> None:
        self.sk.sendto(msg.pack(packer or self.packer), self.sitl)

    def close(self) -> None:
        self.sk.close()


def _take_offboard(sp, seconds_up: float = 1.0) -> None:
    """Arm, OFFBOARD, and climb on the offboard link (the companion's ids)."""
    sp.wait_type("HEARTBEAT", 5.0)
    end = time.monotonic() + 0.7
    while time.monotonic() < end:
        sp.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.0)
        sp.recv(0.02)
    assert sp.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert sp.command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD).result == mav.MAV_RESULT_ACCEPTED
    _hover(sp, seconds_up)


def _hover(sp, seconds: float, thrust: float = 0.62) -> list:
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        sp.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, thrust)
        got += sp.recv(0.02)
    return got


def _texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def test_second_controller_with_the_owners_ids_on_the_gcs_link_cannot_land_the_vehicle():
    gcs = Peer()
    sp = SitlProcess("--gcs", f"udpout:127.0.0.1:{gcs.port}")
    try:
        _take_offboard(sp)
        gcs.recv(0.3)
        assert gcs.sitl is not None, "the SITL sends nothing on its GCS link"
        impostor = mav.MAVLink(None, srcSystem=COMPANION_IDS[0], srcComponent=COMPANION_IDS[1])
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0), impostor)
        n_sp = 0
        got, ggot = [], []
        end = time.monotonic() + 1.2
        while time.monotonic() < end:    # the owner hovers; the impostor cuts the thrust
            sp.mav.set_attitude_target_send(0, 1, 1, IGNORE_RATES, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.62)
            gcs.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, IGNORE_RATES, [1.0, 0, 0, 0], 0, 0, 0, 0.0),
                     impostor)
            n_sp += 1
            got += sp.recv(0.01)
            ggot += gcs.recv(0.01)
        acks = [m for m in ggot if m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_NAV_LAND]
        assert acks and acks[0].result == mav.MAV_RESULT_DENIED, acks
        modes = [modes_from_custom(m.custom_mode)[0] for m in got if m.get_type() == "HEARTBEAT"]
        assert modes and all(mm == MainMode.OFFBOARD for mm in modes), modes
        assert any("second controller" in t for t in _texts(got)), _texts(got)
        got += sp.recv(1.2)
        assert _rejections(got).get("owner_ids_other_link", 0) >= 0.95 * (n_sp + 1), (_rejections(got), n_sp)
        # the GCS with its own ids still may land the vehicle: only the impersonation was refused
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))
        ack = [m for m in gcs.recv(0.5) if m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_NAV_LAND]
        assert ack and ack[0].result == mav.MAV_RESULT_ACCEPTED
    finally:
        sp.close()
        gcs.close()


def test_param_list_storm_draws_a_bounded_number_of_replies():
    sp = SitlProcess()
    try:
        sp.wait_type("HEARTBEAT", 5.0)
        n_req = 500
        got = []
        for i in range(n_req):            # 1000 requests/s for 0.5 s from one sender
            sp.mav.param_request_list_send(1, 1)
            if i % 10 == 9:
                got += sp.recv(0.01)
        got += sp.recv(1.5)
        values = [m for m in got if m.get_type() == "PARAM_VALUE"]
        count = values[0].param_count
        # unlimited, each request drew the whole list (count × n_req = 30,000 replies)
        assert len(values) < 2500, len(values)
        assert {m.param_index for m in values} == set(range(count))     # and the list was delivered
        assert _rejections(got).get("rate_limited", 0) > 0
    finally:
        sp.close()


def test_oversize_and_junk_datagrams_are_dropped_counted_and_only_sampled(tmp_path):
    rec = tmp_path / "s.mcap"
    sp = SitlProcess("--record", str(rec))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sp.wait_type("HEARTBEAT", 5.0)
        addr = next(iter(sp.client.clients))
        rng = np.random.default_rng(1)
        n_big, n_junk = 200, 3000
        for i in range(n_junk):
            stranger.sendto(bytes(rng.integers(0, 256, size=int(rng.integers(1, 280)), dtype=np.uint8)), addr)
            if i % 15 == 0 and i // 15 < n_big:
                stranger.sendto(os.urandom(60_000), addr)
            if i % 100 == 0:
                sp.recv(0.005)
        ack = sp.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == mav.MAV_RESULT_ACCEPTED          # still answering
    finally:
        stranger.close()
        sp.close()
    counts = summary_counts(rec)
    link = read_metadata(rec)["sitl_link_counts"]
    assert int(link["sitl.rejected.oversize"]) >= 0.95 * n_big
    junk = int(link["sitl.offboard.junk"])
    assert junk >= 0.95 * (n_big + n_junk)
    sampled = counts.get("/mavlink/raw/sitl.offboard.junk", 0)
    assert 0 < sampled <= JUNK_SAMPLE_FIRST + junk // JUNK_SAMPLE_EVERY + 1, sampled
    assert rec.stat().st_size < 2_000_000                  # 200 × 60 KB were not recorded


def test_every_command_is_acknowledged_and_absurd_takeoff_refused():
    sp = SitlProcess()
    try:
        sp.wait_type("HEARTBEAT", 5.0)
        for cmd, p in ((mav.MAV_CMD_GET_MESSAGE_INTERVAL, (1e30,)), (mav.MAV_CMD_REQUEST_MESSAGE, (float("nan"),)),
                       (mav.MAV_CMD_SET_MESSAGE_INTERVAL, (1e30, 1000.0)),
                       (mav.MAV_CMD_REQUEST_MESSAGE, (mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL, -5.0)), (31999, ())):
            ack = sp.command(cmd, *p)
            assert ack.result != mav.MAV_RESULT_ACCEPTED, (cmd, p)
        assert sp.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
        ack = sp.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1e30)
        assert ack.result == mav.MAV_RESULT_DENIED
    finally:
        sp.close()


def _lockstep_speed(gcs_odometry_hz: float, wall_s: float = 3.0) -> tuple[float, list, int]:
    """Answer every ODOMETRY of a lockstep SITL for ``wall_s``: (sim s advanced, texts, GCS ODOMETRYs)."""
    gcs = Peer()
    sp = SitlProcess("--gcs", f"udpout:127.0.0.1:{gcs.port}", realtime=False)
    t_us, texts, n_gcs = 0, [], 0
    try:
        end = time.monotonic() + 30.0
        while gcs.sitl is None and time.monotonic() < end:
            gcs.recv(0.05)
            sp.recv(0.01)
        if gcs_odometry_hz:
            gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                      mav.MAVLINK_MSG_ID_ODOMETRY, 1e6 / gcs_odometry_hz,
                                                      0, 0, 0, 0, 0))
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            for m in sp.recv(0.005, early=True):
                if m.get_type() == "ODOMETRY":
                    t_us = m.time_usec
                    sp.mav.set_attitude_target_send(t_us // 1000, 1, 1, IGNORE_RATES, [1.0, 0, 0, 0], 0, 0, 0, 0.0)
                elif m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
            n_gcs += sum(1 for m in gcs.recv(0.0) if m.get_type() == "ODOMETRY")
    finally:
        sp.close()
        gcs.close()
    return t_us * 1e-6, texts, n_gcs


def test_a_passive_gcs_asking_for_odometry_costs_lockstep_nothing():
    sim_s, texts, n_gcs = _lockstep_speed(40.0)
    assert n_gcs > 40, n_gcs                                   # the GCS got its 40 Hz stream
    assert not [t for t in texts if "no setpoint" in t], texts  # and no state waited for its answer
    # one unanswered GCS state costs the 1 s lockstep time-out: 3 s of wall would give < 3 s of sim
    assert sim_s > 3.0, sim_s


def test_a_flood_keeps_80_percent_of_the_simulation_speed():
    # the flight completes under a flood, every junk datagram is rejected, and what the SITL spends
    # on junk (thread CPU time, so not the machine's load) at 50k datagrams/s is at most 20 % of the
    # sim's time; the wall-clock RTF ratio itself is the benchmark's (python -m harness.soak
    # --flood-bench), since it depends on what else the machine runs
    from harness.soak import flood_bench
    r = flood_bench(10_000.0, sim_s=5.0)
    assert r["completed"], r
    assert sum(r["flood_rejected"].values()) > 10_000
    assert r["junk_cost_us"] * 1e-6 * 50_000.0 <= 0.2, r


def _python_with_fsize_limit(tmp_path, limit: int) -> str:
    """An executable that runs this Python with RLIMIT_FSIZE = ``limit`` bytes."""
    w = tmp_path / "python-fsize"
    w.write_text(f"#!{sys.executable}\nimport os, resource, sys\n"
                 f"resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))\n"
                 f"os.execv({sys.executable!r}, [{sys.executable!r}] + sys.argv[1:])\n")
    w.chmod(0o755)
    return str(w)


def test_full_disk_stops_the_recording_cleanly_and_the_sitl_flies_on(tmp_path, monkeypatch):
    rec = tmp_path / "s.mcap"
    monkeypatch.setattr(sys, "executable", _python_with_fsize_limit(tmp_path, 120_000))
    sp = SitlProcess("--record", str(rec), "--duration", "14")
    monkeypatch.undo()
    try:
        sp.wait_type("HEARTBEAT", 5.0)
        assert sp.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
        assert sp.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, float("nan")).result == mav.MAV_RESULT_ACCEPTED
        sp.wait_type("STATUSTEXT", 12.0, lambda m: "recording stopped" in m.text)
        after = sp.recv(1.0)
        z = [m.z for m in after if m.get_type() == "LOCAL_POSITION_NED"]
        assert z and min(z) < -1.0, z                       # airborne, still reporting after the disk filled
        assert sp.proc.wait(30) == 0
    finally:
        sp.close()
    err = sp.err()
    assert "Traceback" not in err and sum("recording stopped" in ln for ln in err.splitlines()) == 1, err
    assert rec.stat().st_size <= 120_000
    with open(rec, "rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages())
    assert n > 100


EXIT_BOUND_S = 1.0     # s from the parent's death to the SITL's exit (issue 14), CPU waits excluded


def _assert_exits_in_time(pid: int, after: str) -> None:
    """The SITL ``pid`` is gone within EXIT_BOUND_S of now, not counting the time it waited for a
    CPU (a loaded machine's, not the SITL's: the wall time itself is bounded at 30 s)."""
    wall, starved = wait_gone(pid, 30.0, f"SITL after {after}")
    assert wall - starved <= EXIT_BOUND_S, f"SITL took {wall:.2f} s after {after} ({starved:.2f} s waiting for a CPU)"


def test_sitl_exits_within_1s_of_its_parent_pids_death_with_a_finished_recording(tmp_path):
    rec = tmp_path / "s.mcap"
    keeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    sp = SitlProcess("--record", str(rec), "--parent-pid", str(keeper.pid))
    try:
        sp.wait_type("HEARTBEAT", 5.0)
        keeper.kill()
        keeper.wait()                 # reaped: the pid is gone, as when a parent dies
        _assert_exits_in_time(sp.proc.pid, "its --parent-pid died")   # a zombie until sp.proc.wait
        assert sp.proc.wait(5) == 0
    finally:
        keeper.kill()
        sp.close()
    with open(rec, "rb") as f:
        assert make_reader(f).get_summary() is not None       # finished: summary written


def test_sitl_dies_with_a_killed_direct_parent():
    client = Peer()
    code = ("import os, subprocess, sys, time; "
            "p = subprocess.Popen([sys.executable, '-m', 'sitl', '--gcs', 'none', '--link', sys.argv[1], "
            "'--parent-pid', str(os.getpid())]); print(p.pid, flush=True); time.sleep(120)")
    mid = subprocess.Popen([sys.executable, "-c", code, f"udpout:127.0.0.1:{client.port}"], stdout=subprocess.PIPE,
                           text=True)
    try:
        pid = int(mid.stdout.readline())
        end = time.monotonic() + SITL_START_TIMEOUT_S     # start-up: seconds under load, a bound only
        while client.sitl is None and time.monotonic() < end:
            client.recv(0.05)
        assert client.sitl is not None, "the SITL never started"
        os.kill(mid.pid, signal.SIGKILL)        # no chance to clean up: PR_SET_PDEATHSIG / the pid check
        mid.wait()
        _assert_exits_in_time(pid, "its direct parent was SIGKILLed")
    finally:
        mid.kill()
        client.close()
