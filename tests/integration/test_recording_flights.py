"""Recordings of real flights (issue 4): validity, counts, schemas, kill/interrupt, export, replay."""

from __future__ import annotations

import collections
import json
import math
import re
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import pytest

from harness.sched import run_queue_wait_s
from mavlink_defs.recording.errors import RecordingError
from mavlink_defs.mav import mav
from mavlink_defs.recording.reader import (iter_messages, iter_raw, read_metadata, summary_counts,
                                           topics, validate)
from tests.integration.helpers import read_stderr_until

pytestmark = pytest.mark.integration


def _count_frames(chunks) -> collections.Counter:
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    c = collections.Counter()
    for data in chunks:
        for m in parser.parse_buffer(bytearray(data)) or []:
            c[m.get_msgId()] += 1
    return c


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """One short lockstep flight of the paper scenario, recorded (both sides, merged)."""
    d = tmp_path_factory.mktemp("flight")
    log, out = d / "flight.mcap", d / "result.json"
    p = subprocess.run([sys.executable, "-m", "companion", "fly", "--scenario", "paper", "--duration", "3",
                        "--quiet", "--log", str(log), "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return log, json.loads(out.read_text())


def test_flight_file_is_crc_valid_and_holds_both_sides(flight):
    log, result = flight
    rep = validate(log)
    assert rep.data_crc_checked and rep.messages > 1000
    t = topics(log)
    for topic in ("/mavlink/raw/companion.rx", "/mavlink/raw/companion.tx", "/mavlink/raw/sitl.offboard.rx",
                  "/mavlink/raw/sitl.offboard.tx", "/sitl/truth", "/companion/internals", "/tf",
                  "/companion/reference", "/mavlink/sitl/ODOMETRY"):
        assert topic in t, topic
    assert t["/tf"] == "foxglove.FrameTransform" and t["/companion/reference"] == "foxglove.PoseInFrame"
    meta = read_metadata(log)
    assert meta["flight"]["controller"] == "hgdo-nn-afsmc" and meta["scenario"]["seed"] == "1"
    assert len(meta["versions"]["dialect_sha256"]) == 64
    # sorted by time
    times = [t_ for t_, _, _ in iter_messages(log)]
    assert times == sorted(times)


def test_raw_channel_counts_equal_frames_counted_at_the_sockets(flight):
    log, result = flight
    counts = summary_counts(log)
    meta = read_metadata(log)
    socket_counts = {**meta["sitl_link_counts"], **meta["companion_link_counts"]}
    for direction, n in socket_counts.items():
        assert counts.get(f"/mavlink/raw/{direction}", 0) == int(n), direction
    assert result["link_frames"]["companion.rx"] == int(socket_counts["companion.rx"])
    # what one side sent is what the other received, up to the frames in flight when the
    # companion closed its socket (it stops first; the SITL is stopped after it)
    c = {k: int(v) for k, v in socket_counts.items()}
    assert 0 <= c["sitl.offboard.tx"] - c["companion.rx"] <= 5
    assert 0 <= c["companion.tx"] - c["sitl.offboard.rx"] <= 5


def test_every_decoded_message_validates_against_its_schema(flight):
    log, _ = flight
    from mcap.reader import make_reader
    seen = 0
    with open(log, "rb") as f:
        validators = {}
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding != "json":
                continue
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))
            seen += 1
    assert seen > 1000


def test_export_tlog_reads_back_in_mavlogdump_with_the_same_counts(flight, tmp_path):
    log, _ = flight
    tlog = tmp_path / "f.tlog"
    p = subprocess.run([sys.executable, "-m", "companion", "export", str(log), "--tlog", str(tlog)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    want = _count_frames(d for _, _, d in iter_raw(log, ["sitl.offboard.rx", "sitl.offboard.tx"]))
    dump = Path(sys.executable).parent / "mavlogdump.py"
    p = subprocess.run([sys.executable, str(dump), str(tlog)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    got = collections.Counter()
    for line in p.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3:
            name = parts[2]
            # mavlogdump's default dialect lacks ESC_STATUS (291), added by our dialect
            mid = 291 if name == "UNKNOWN_291" else getattr(mav, f"MAVLINK_MSG_ID_{name}", None)
            if mid is not None:
                got[mid] += 1
    assert got == want


def test_replay_check_is_exact_and_catches_tampering(flight, tmp_path):
    log, result = flight
    p = subprocess.run([sys.executable, "-m", "companion", "replay", str(log), "--check"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "largest difference from the recording 0" in p.stdout
    # every controller step of the flight was re-run and compared, not the first few
    n = int(re.search(r"re-ran (\d+) controller steps", p.stdout).group(1))
    assert n >= result["steps"] - 1 and n > 1000, (n, result["steps"])
    # GIVEN the same file with one recorded setpoint changed late in the flight (the 5th from the end)
    from tests.replay_tamper import flown_stamps, tamper
    fly = flown_stamps(log)
    assert n == len(fly)
    tampered = tmp_path / "tampered.mcap"
    assert tamper(log, tampered, fly[-5])
    p = subprocess.run([sys.executable, "-m", "companion", "replay", str(tampered), "--check"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "largest difference from the recording 0\n" not in p.stdout


SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)   # Linux asm-generic value; Python does not export it
REPLAY_WINDOW_S = 0.1     # s of recording per lower-envelope window (about 60 frames)


def _recv_stamped(sock: socket.socket, timeout_s: float) -> tuple[float, bytes]:
    """One datagram and the kernel's receive stamp [s, CLOCK_REALTIME] (needs SO_TIMESTAMPNS on).

    On loopback the kernel stamps a datagram when the sender's ``sendto`` queues it, so the
    stamp is the sender's send time, whenever this (receiving) process gets scheduled.
    """
    sock.settimeout(timeout_s)
    data, anc, _, _ = sock.recvmsg(65535, 64)
    for level, kind, raw in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("qq", raw[:16])
            return sec + nsec * 1e-9, data
    raise AssertionError("no SO_TIMESTAMPNS stamp on a received datagram")


def test_replay_to_a_listener_keeps_order_and_timing(flight):
    log, _ = flight
    from companion.replay import fc_side_frames
    frames = fc_side_frames(log)
    # the first 1.5 s of the recording
    t0 = frames[0][0]
    n_expected = sum(1 for t, _ in frames if t - t0 <= 1.5e9)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)   # a descheduled test loses nothing
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    p = subprocess.Popen([sys.executable, "-m", "companion", "replay", str(log), "--to",
                          f"udpout:127.0.0.1:{port}", "--speed", "1"], stdout=subprocess.DEVNULL)
    try:
        # the first frame waits for the replayer's start-up (imports, reading the file: seconds under load)
        got = [_recv_stamped(sock, 120.0)]
        cpu_wait0 = run_queue_wait_s(p.pid)
        while len(got) < n_expected:
            got.append(_recv_stamped(sock, 5.0))
        cpu_wait1 = run_queue_wait_s(p.pid)
    finally:
        p.terminate()
        p.wait(timeout=10)
        sock.close()
    assert [d for _, d in got] == [d for _, d in frames[:n_expected]], "frames out of order or changed"
    # GIVEN each frame's send time (kernel stamp) minus its recorded offset: its lateness plus the
    # replay's start. Load only ever delays a send, never advances it, and the replayer catches up
    # on the recorded schedule, so the earliest frame of each 0.1 s window is on schedule (0.02 ms
    # at load average 10 on 2 cores, where single frames are 16 ms late). THEN those window minima
    # agree within 5 ms (the bound) over the whole 1.5 s: a replay at 2x drifts 750 ms,
    # one sending everything at once 1.5 s, one that never catches up by its accumulated lag.
    # A whole window can still be late when the replayer waits that long for a CPU (37 ms seen
    # beside six busy loops and two test workers): the bound allows the replayer's run-queue wait
    # over the replay, which the kernel counts (a loaded machine's time, not the replayer's).
    late = [stamp - (t - t0) * 1e-9 for (stamp, _), (t, _) in zip(got, frames)]
    n_win = round(1.5 / REPLAY_WINDOW_S)
    windows = [math.inf] * n_win
    for (t, _), x in zip(frames, late):
        k = min(int((t - t0) * 1e-9 / REPLAY_WINDOW_S), n_win - 1)   # the frames at exactly 1.5 s: the last
        windows[k] = min(windows[k], x)
    envelope = [w - min(late) for w in windows]
    starved = (cpu_wait1 - cpu_wait0) if cpu_wait0 is not None and cpu_wait1 is not None else 0.0
    assert max(envelope) < 0.005 + starved, f"{[round(e * 1e3, 2) for e in envelope]} ms, {starved:.3f} s starved"
    # and never faster than recorded, whatever the load (which only lengthens the span; 10 %: the
    # first frame may be late by up to 150 ms): 2x and all-at-once fail this alone
    span_rec = (frames[n_expected - 1][0] - t0) * 1e-9
    assert got[-1][0] - got[0][0] > 0.9 * span_rec, (got[-1][0] - got[0][0], span_rec)


def test_sigkill_then_recover_loses_at_most_the_last_second(tmp_path):
    from mavlink_defs.proc import free_udp_port
    rec = tmp_path / "killed.mcap"
    port = free_udp_port()
    p = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", "delivery", "--realtime",
                          "--link", f"udpout:127.0.0.1:{port}", "--gcs", "none", "--record", str(rec)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t_start = time.monotonic()
    deadline = t_start + 20
    while (not rec.exists() or rec.stat().st_size < 200_000) and time.monotonic() < deadline:
        time.sleep(0.05)       # polling a file's growth: the only observable here, bounded by deadline
    time.sleep(1.5)
    kill_utc_ns = time.time_ns()
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    with pytest.raises(RecordingError):
        validate(rec)                  # killed: no footer
    out = tmp_path / "recovered.mcap"
    r = subprocess.run([sys.executable, "-m", "companion", "recover", str(rec), "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    validate(out)
    last = max(t for t, _, _ in iter_messages(out))
    # real-time run: sim time tracks wall time from the SITL's own sim-time zero (its sitl_clock
    # record), so the loss is the kill's sim time minus the last message kept (≤ 1 s flush + slack)
    t0_utc_ns = int(read_metadata(out)["sitl_clock"]["utc_start_ns"])
    sim_at_kill = (kill_utc_ns - t0_utc_ns) * 1e-9
    assert last * 1e-9 >= sim_at_kill - 1.0 - 0.25, (last * 1e-9, sim_at_kill)


def _wait_stderr(p, text: str, timeout: float) -> str:
    """Read the child's stderr until ``text`` appears (bounded), return what was read."""
    return read_stderr_until(p, text, timeout).decode(errors="replace")


@pytest.mark.parametrize(("sig", "inherited"), [(signal.SIGINT, "default"), (signal.SIGINT, "ignored"),
                                                  (signal.SIGTERM, "default")])
def test_sigint_mid_flight_leaves_a_finished_file(tmp_path, sig, inherited):
    """Also when started with SIGINT ignored, as ``sh`` starts ``cmd &`` (Python would then ignore it);
    SIGTERM ends it the same way. One line, exit code 128 + the signal's number."""
    log = tmp_path / "int.mcap"
    pre = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if inherited == "ignored" else None
    p = subprocess.Popen([sys.executable, "-m", "companion", "fly", "--scenario", "paper",
                          "--log", str(log), "--realtime"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, preexec_fn=pre)
    try:
        _wait_stderr(p, "|e_p|", 60)          # the progress line: flying in OFFBOARD
    finally:
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    name = signal.Signals(sig).name
    assert p.returncode == 128 + sig, (p.returncode, err[-500:])
    assert err.decode().strip().splitlines()[-1] == f"companion: stopped by {name}", err[-500:]
    assert b"Traceback" not in err, err[-800:]
    rep = validate(log)
    assert rep.messages > 100
    assert "/companion/sample" in topics(log) and "/sitl/truth" in topics(log)
