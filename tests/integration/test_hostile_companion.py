"""Hostile links and unlucky users against the companion (issue 14, companion side).

Real processes over loopback UDP: the companion and the SITL started by their command lines,
strangers and ground stations as sockets in this test. Every wait is bounded.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness.sched import run_queue_wait_s
from mavlink_defs.mav import connect, mav
from mavlink_defs.proc import free_udp_port
from mavlink_defs.px4_modes import AutoSubMode, MainMode, modes_from_custom
from mavlink_defs.recording.reader import validate
from tests.integration.procs import gone, wait_gone
from tests.integration.test_recording_flights import _wait_stderr

pytestmark = pytest.mark.integration
KEY_TEXT = "hostile-companion-test-key"


def _sitl(port: int, *extra: str, scenario: str = "paper", lockstep: bool = True, gcs: str = "none",
          env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", scenario, "--link",
                             f"udpout:127.0.0.1:{port}", "--gcs", gcs, "--lockstep" if lockstep else "--realtime",
                             *extra], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)


def _companion(*args: str, env=None, preexec_fn=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "companion", "fly", *args], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, preexec_fn=preexec_fn)


@contextlib.contextmanager
def _reaped(*procs):
    """Kill whatever is still running on the way out."""
    try:
        yield
    finally:
        for p in procs:
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()


def _wait_bound(port: int, proc, timeout: float = 60.0) -> None:
    """Until ``port`` is taken (our own bind fails: nobody may share it), bounded."""
    deadline = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return
        finally:
            s.close()
        assert proc.poll() is None, f"companion exited before binding: {proc.stderr.read()[-500:]!r}"
        assert time.monotonic() < deadline, f"companion did not bind port {port} within {timeout} s"
        time.sleep(0.05)


def _heartbeat_frame(sysid: int, compid: int) -> bytes:
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return bytes(m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0,
                                    mav.MAV_STATE_STANDBY).pack(m))


def _forged_odometry() -> bytes:
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    return bytes(m.odometry_encode(int(1e15), mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, 0, 0, -5,
                                   [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [float("nan")] * 21, [float("nan")] * 21,
                                   0, mav.MAV_ESTIMATOR_TYPE_VIO, 100).pack(m))


def _drain(sock: socket.socket) -> int:
    n = 0
    sock.setblocking(False)
    while True:
        try:
            sock.recvfrom(65535)
            n += 1
        except BlockingIOError:
            return n


def _stranger_flight(tmp_path: Path, companion_args: tuple, sitl_args: tuple, junk: list[bytes], env=None):
    """A stranger sends ``junk`` to the companion's port before and during a short paper flight;
    returns (companion process, its stderr, its JSON result or None, datagrams the stranger got)."""
    port = free_udp_port()
    out = tmp_path / "r.json"
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    comp = _companion("--scenario", "paper", "--duration", "2", "--connect", f"udpin:127.0.0.1:{port}",
                      "--quiet", "--log", "none", "--json", str(out), *companion_args, env=env)
    sitl = None
    with _reaped(comp):
        _wait_bound(port, comp)
        for d in junk:                       # before the autopilot: nothing may lock onto us
            stranger.sendto(d, ("127.0.0.1", port))
        sitl = _sitl(port, *sitl_args, env=env)
        with _reaped(sitl):
            deadline = time.monotonic() + 300
            while comp.poll() is None:       # and during the flight
                assert time.monotonic() < deadline, "the flight did not end within 300 s"
                for d in junk:
                    stranger.sendto(d, ("127.0.0.1", port))
                time.sleep(0.05)
        err = comp.stderr.read().decode()
    got = _drain(stranger)
    stranger.close()
    return comp, err, (json.loads(out.read_text()) if out.exists() else None), got


def test_stranger_receives_nothing_and_forged_state_is_ignored(tmp_path):
    # GIVEN a stranger sending one byte, a forged ODOMETRY (time_usec = 1e15) and a heartbeat with
    # the companion's own ids to its port WHEN the companion flies THEN the stranger gets 0 datagrams,
    # the flight completes, the stranger is counted and the duplicate ids are warned about
    comp, err, r, got = _stranger_flight(tmp_path, (), (), [b"\x00", _forged_odometry(),
                                                           _heartbeat_frame(1, mav.MAV_COMP_ID_ONBOARD_COMPUTER)])
    assert comp.returncode == 0, err[-800:]
    assert got == 0, f"the stranger received {got} datagrams"
    assert r["completed"] and r["rejected"].get("stranger", 0) > 0, r["rejected"]
    assert "another component with our ids 1/191" in err, err[-800:]


def test_with_signing_an_unsigned_heartbeat_does_not_lock_the_link(tmp_path):
    # GIVEN signing on both sides and a stranger sending unsigned autopilot heartbeats (1/1) first
    # WHEN the signed SITL comes THEN the link locks onto it, never onto the stranger
    env = dict(os.environ, MAVLINK_SIGNING_KEY=KEY_TEXT)
    comp, err, r, got = _stranger_flight(tmp_path, ("--signing",), ("--mav-sign-cfg", "1"),
                                         [_heartbeat_frame(1, 1)], env=env)
    assert comp.returncode == 0, err[-800:]
    assert got == 0, f"the stranger received {got} datagrams"
    assert r["completed"] and r["signing"]


def test_second_companion_on_the_same_port_fails_to_bind_with_one_line():
    port = free_udp_port()
    first = _companion("--scenario", "paper", "--connect", f"udpin:127.0.0.1:{port}", "--quiet", "--log", "none")
    with _reaped(first):
        _wait_bound(port, first)
        p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "paper", "--connect",
                            f"udpin:127.0.0.1:{port}", "--quiet", "--log", "none"],
                           capture_output=True, text=True, timeout=60)
        assert first.poll() is None, "the first companion lost its port"
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"cannot bind udpin:127.0.0.1:{port}" in lines[0] and "in use" in lines[0], p.stderr


def _gcs_takeover(tmp_path: Path, action: str, *companion_args: str):
    """A delivery flight; once the FC reports OFFBOARD, a GCS (255/190) switches to AUTO.LOITER or
    force-disarms. Returns (companion, stderr, s from the FC's first heartbeat reporting the loss
    (the GCS gets it in the same simulation step) to the companion's exit, less the time the
    companion waited for a CPU meanwhile, JSON result or None)."""
    port, gport = free_udp_port(), free_udp_port()
    out = tmp_path / "r.json"
    gcs = connect(f"udpin:127.0.0.1:{gport}", source_system=255, source_component=190)
    comp = _companion("--scenario", "delivery", "--connect", f"udpin:127.0.0.1:{port}", "--quiet",
                      "--log", "none", "--json", str(out), *companion_args)
    sitl = _sitl(port, scenario="delivery", gcs=f"udpout:127.0.0.1:{gport}")
    with _reaped(comp, sitl):
        deadline = time.monotonic() + 180
        while True:
            assert time.monotonic() < deadline and comp.poll() is None, "no OFFBOARD on the GCS link"
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if (hb is not None and hb.get_srcComponent() == 1 and modes_from_custom(hb.custom_mode)[0]
                    == MainMode.OFFBOARD and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
                break
        if action == "loiter":
            gcs.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                      MainMode.AUTO, AutoSubMode.LOITER, 0, 0, 0, 0)
        else:
            gcs.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)
        reported = False
        while not reported and comp.poll() is None:
            assert time.monotonic() < deadline, "the FC never reported the takeover"
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
            if hb is not None and hb.get_srcComponent() == 1 and not (
                    modes_from_custom(hb.custom_mode)[0] == MainMode.OFFBOARD
                    and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
                reported = True
        # the companion's exit from here: wall time less its waits for a CPU (a loaded machine's)
        wall, starved = wait_gone(comp.pid, 300.0, "the companion did not stop (or finish) after the takeover")
        comp.wait()
        took = wall - starved
        err = comp.stderr.read().decode()
    gcs.close()
    return comp, err, took, (json.loads(out.read_text()) if out.exists() else None)


@pytest.mark.parametrize("action, why", [("loiter", "left OFFBOARD for AUTO.LOITER"), ("disarm", "disarmed")])
def test_offboard_taken_away_stops_the_companion_within_1s(tmp_path, action, why):
    comp, err, took, r = _gcs_takeover(tmp_path, action)
    assert comp.returncode != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "control lost" in lines[0] and why in lines[0], err[-800:]
    # PX4 reports its mode only in its 1 Hz heartbeat: within 1 s of that report the companion is out
    assert took < 1.0, f"{took:.2f} s from the FC's report to the companion's exit"
    assert r is None


def test_offboard_taken_away_with_resume_takes_control_back(tmp_path):
    comp, err, took, r = _gcs_takeover(tmp_path, "loiter", "--resume", "--duration", "10")
    assert "taking control back" in err, err[-800:]
    assert r is not None and len(r["control_lost"]) == 1 and "AUTO.LOITER" in r["control_lost"][0], r
    assert r["steps"] > 0


def _child_sitl(comp, timeout: float = 60.0) -> int:
    """PID of the SITL the companion started (its child), bounded."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = Path(f"/proc/{comp.pid}/task/{comp.pid}/children").read_text().split()
        for k in kids:
            with contextlib.suppress(OSError):
                if b"sitl" in Path(f"/proc/{k}/cmdline").read_bytes():
                    return int(k)
        time.sleep(0.05)
    raise AssertionError("the companion did not start a SITL")


def _flying(tmp_path: Path, *args: str):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    comp = _companion("--scenario", "delivery", "--log", "none", *args, env=env)
    return comp, env


def test_state_stream_stopping_stops_the_companion(tmp_path):
    # GIVEN a lockstep flight with the bundled SITL WHEN the SITL freezes (SIGSTOP) THEN the
    # companion reports the stopped state stream within the lockstep timeout (1 s) and exits
    comp, _ = _flying(tmp_path)
    with _reaped(comp):
        _wait_stderr(comp, "|e_p|", 120)
        pid = _child_sitl(comp)
        os.kill(pid, signal.SIGSTOP)
        t0, rq0 = time.monotonic(), run_queue_wait_s(comp.pid)
        _wait_stderr(comp, "state stream stopped", 10)
        took = time.monotonic() - t0 - (run_queue_wait_s(comp.pid) - rq0)   # its waits for a CPU excluded
        rc = comp.wait(timeout=30)
    assert rc != 0
    # the lockstep timeout (1 s), then the SITL is stopped (its file finished) before the line is printed
    assert took < 1.0 + 1.0, took
    assert gone(pid)


def test_companion_killed_takes_its_sitl_with_it(tmp_path):
    comp, env = _flying(tmp_path)
    with _reaped(comp):
        _wait_stderr(comp, "|e_p|", 120)
        pid = _child_sitl(comp)
        comp.send_signal(signal.SIGKILL)
        comp.wait()
    wait_gone(pid, 15.0, "the SITL outlived its companion")     # a bound on the orphan, not a deadline
    # the killed companion could not clean up; the next one sweeps its directory
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "paper", "--duration", "0.2",
                        "--quiet", "--log", "none"], capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    assert not list(tmp_path.glob("companion-*")), list(tmp_path.iterdir())


def test_sitl_crash_is_reported_with_its_exit_code_and_nothing_left_behind(tmp_path):
    comp, _ = _flying(tmp_path)
    with _reaped(comp):
        _wait_stderr(comp, "|e_p|", 120)
        os.kill(_child_sitl(comp), signal.SIGKILL)
        rc = comp.wait(timeout=30)
        err = comp.stderr.read().decode()
    assert rc != 0
    assert "SITL exited with code -9" in err, err[-500:]
    assert not list(tmp_path.glob("companion-*")), list(tmp_path.iterdir())


@pytest.mark.parametrize("flag, path", [("--log", "/proc/x.mcap"), ("--log", "{tmp}"), ("--json", "/proc/x.json"),
                                        ("--json", "/etc/hostname/x.json")])
def test_bad_output_path_is_refused_before_the_flight(tmp_path, flag, path):
    path = path.format(tmp=tmp_path)
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "delivery", "--quiet", flag, path],
                       capture_output=True, text=True, timeout=120, env=dict(os.environ, TMPDIR=str(tmp_path)))
    took = time.monotonic() - t0
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0] and path in lines[0], p.stderr
    assert took < 20, f"{took:.1f} s: the flight (47 s of sim) must not have run"
    assert not list(tmp_path.glob("companion-*"))


def test_full_disk_stops_the_recording_cleanly_and_the_flight_completes(tmp_path):
    # GIVEN a companion whose files may not exceed 256 KB (ulimit -f) WHEN its recording outgrows
    # that THEN the recording stops as a valid file, one line says so, the flight completes, the
    # JSON result is written
    limit = 256 * 1024
    port = free_udp_port()
    log, out = tmp_path / "r.mcap", tmp_path / "r.json"

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    comp = _companion("--scenario", "paper", "--duration", "8", "--connect", f"udpin:127.0.0.1:{port}",
                      "--quiet", "--log", str(log), "--json", str(out), preexec_fn=small_files)
    sitl = _sitl(port)
    with _reaped(comp, sitl):
        try:
            comp.wait(timeout=300)
        except subprocess.TimeoutExpired:
            raise AssertionError("the flight did not end within 300 s") from None
        err = comp.stderr.read().decode()
    assert comp.returncode == 0, err[-800:]
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("companion:")]
    assert len(lines) == 1 and "recording stopped" in lines[0] and "disk full" in lines[0], err[-800:]
    r = json.loads(out.read_text())
    assert r["completed"] and r["recording_errors"], r.get("recording_errors")
    assert log.stat().st_size <= limit
    assert validate(log).messages > 0


def test_state_exchange_keeps_the_link_alive_without_heartbeats():
    # GIVEN an autopilot whose heartbeats stop (a starved thread) while its states keep coming
    # WHEN 4 s pass (more than the 3 s heartbeat timeout) THEN the link is alive; once the
    # states stop too, HeartbeatLost comes within the bound
    import threading

    from companion.errors import HeartbeatLost
    from companion.link.client import MavlinkClient
    port = free_udp_port()
    client = MavlinkClient(f"udpin:127.0.0.1:{port}")
    stop = threading.Event()

    def autopilot():
        c = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        c.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_ACTIVE)
        t_us = 0
        while not stop.wait(0.01):
            t_us += 10_000
            c.mav.odometry_send(t_us, mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, 0, 0, -1, [1, 0, 0, 0],
                                0, 0, 0, 0, 0, 0, [float("nan")] * 21, [float("nan")] * 21, 0,
                                mav.MAV_ESTIMATOR_TYPE_VIO, 100)
        c.close()
    th = threading.Thread(target=autopilot, daemon=True)
    th.start()
    try:
        client.wait_heartbeat(10.0)
        t_end = time.monotonic() + 4.0
        while time.monotonic() < t_end:
            client.heartbeat_tick()          # raises HeartbeatLost if the states did not count
            if client.wait_readable(0.05):
                client.poll()
        stop.set()
        th.join(timeout=5)
        t_stop = time.monotonic()
        with pytest.raises(HeartbeatLost):
            while time.monotonic() - t_stop < 6.0:
                client.heartbeat_tick()
                if client.wait_readable(0.05):
                    client.poll()
        assert time.monotonic() - t_stop < 3.0 + 0.5
    finally:
        stop.set()
        client.close()
