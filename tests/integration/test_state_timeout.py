"""``companion fly --state-timeout S``: how long the companion waits for a state before it stops.

Real processes over loopback UDP, lockstep: the SITL is frozen (SIGSTOP) for 1.5 s mid-flight.
The default limit in lockstep (1 s) stops the flight; ``--state-timeout 3`` rides it out, flies
on, and still stops once the states stay away longer than that (the heartbeat watchdog, 3 s,
would stop it later).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from mavlink_defs.proc import free_udp_port
from tests.integration.helpers import read_stderr_until

pytestmark = pytest.mark.integration
STALL_S = 1.5          # wall s the SITL is frozen: the stimulus (longer than the 1 s default, shorter than 2 s)
_T = re.compile(rb"t=\s*([0-9.]+) s")


def _last_t(buf: bytearray) -> float:
    """The flight time [s] of the last progress line in ``buf``."""
    return float(_T.findall(bytes(buf))[-1])


def _read_until_t(p: subprocess.Popen, t: float, timeout: float, buf: bytearray) -> None:
    """Read until a progress line shows flight time ≥ ``t`` (the flight moves on), bounded."""
    deadline = time.monotonic() + timeout
    while not _T.findall(bytes(buf)) or _last_t(buf) < t:
        assert time.monotonic() < deadline, f"the flight did not reach t = {t} s: {bytes(buf[-400:])!r}"
        read_stderr_until(p, "|e_p|", deadline - time.monotonic(), buf)


def _pair(*companion_args: str):
    port = free_udp_port()
    comp = subprocess.Popen([sys.executable, "-m", "companion", "fly", "--scenario", "delivery", "--log", "none",
                             "--connect", f"udpin:127.0.0.1:{port}", *companion_args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", "delivery", "--lockstep",
                             "--lockstep-timeout", "10", "--link", f"udpout:127.0.0.1:{port}", "--gcs", "none"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return comp, sitl


def _freeze(sitl: subprocess.Popen, seconds: float) -> None:
    os.kill(sitl.pid, signal.SIGSTOP)
    time.sleep(seconds)                       # the stall itself (the stimulus), not a synchronisation
    os.kill(sitl.pid, signal.SIGCONT)


@pytest.mark.parametrize(("args", "survives", "limit"), [((), False, "1"), (("--state-timeout", "2"), True, "2")])
def test_a_stall_stops_the_flight_only_past_the_state_timeout(args, survives, limit):
    comp, sitl = _pair(*args)
    buf = bytearray()
    try:
        read_stderr_until(comp, "|e_p|", 120, buf)             # flying in OFFBOARD
        t_stall = _last_t(buf)
        _freeze(sitl, STALL_S)
        if survives:
            _read_until_t(comp, t_stall + 2.0, 60, buf)  # the flight moves on after the stall
            assert comp.poll() is None and b"state stream stopped" not in buf, bytes(buf[-400:])
            os.kill(sitl.pid, signal.SIGSTOP)            # and a longer silence still stops it
        read_stderr_until(comp, "state stream stopped", 30, buf)
        rc = comp.wait(timeout=30)
    finally:
        for p in (sitl, comp):
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
                p.kill()
            p.wait()
    assert rc != 0
    assert f"(limit {limit} s)" in buf.decode(errors="replace"), bytes(buf[-400:])


def test_a_bad_state_timeout_is_a_one_line_error():
    r = subprocess.run([sys.executable, "-m", "companion", "fly", "--state-timeout", "nan"], capture_output=True,
                       text=True, timeout=60, check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--state-timeout" in r.stderr, r.stderr[-400:]
