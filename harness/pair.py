"""Start a lockstep companion + SITL pair by their command lines, the SITL's link through a relay.

``harness.soak`` and ``harness.fuzz`` both put a relay (``mavlink_defs.impair.Proxy``) between
the two processes: the companion listens on a port the relay sends to, and the SITL sends its
offboard link to the relay's listening port. Both processes die with the caller, even a
SIGKILLed one (``preexec_die_with_parent``, and ``--parent-pid`` for the SITL).

The relay runs in the caller's loop beside its attacks, so on a loaded 2-core machine the link
itself stalls now and then (1.07 s seen at load 10: an 1800 s soak stopped at t = 654 s on "no
state for 1.03 s", and the 50k-frame fuzz flight at t = 1.07 s). These harnesses test hostile
traffic, not their relay's scheduling: both sides allow ``RELAY_TIMEOUT_S`` (the SITL's
``--lockstep-timeout``, the companion's ``--state-timeout``), below the companion's 3 s heartbeat
watchdog.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Sequence
from typing import IO

from mavlink_defs.proc import preexec_die_with_parent
from mavlink_defs.timebase import us_from_s

__all__ = ["RELAY_TIMEOUT_S", "flight_timeouts", "start_pair"]

RELAY_TIMEOUT_S = 2.5          # wall s without an answer (SITL) or a state (companion) through the relay
_TIMEOUT_T = re.compile(r"no setpoint for t=(\d+) us")     # the SITL's lockstep time-out line


def start_pair(scenario: str, sim_s: float, seed: int, *, companion_port: int, relay_port: int, json_path: str,
               errs: tuple[IO[bytes], IO[bytes]], gcs: str = "none",
               sitl_args: Sequence[str] = ()) -> tuple[subprocess.Popen, subprocess.Popen]:
    """Start ``companion fly`` and the lockstep ``sitl``; returns (companion, SITL).

    Parameters
    ----------
    scenario, seed : str, int
        Both sides fly this scenario with this seed.
    sim_s : float
        Flight length [s of FC time] (the companion's ``--duration``).
    companion_port : int
        Loopback UDP port the companion listens on (``udpin``): the relay's side towards it.
    relay_port : int
        Loopback UDP port the SITL sends its offboard link to (``udpout``).
    json_path : str
        Where the companion writes its result JSON (``--log none``, ``--quiet``).
    errs : (file, file)
        Binary files for the companion's and the SITL's stderr (the SITL runs with ``-v``).
    gcs : str
        The SITL's ``--gcs`` link, ``"none"`` or a connection string.
    sitl_args : sequence of str
        Further SITL options (lockstep re-send, …).
    """
    comp = subprocess.Popen([sys.executable, "-m", "companion", "fly", "--scenario", scenario, "--duration",
                             repr(sim_s), "--seed", str(seed), "--connect", f"udpin:127.0.0.1:{companion_port}",
                             "--log", "none", "--json", json_path, "--quiet",
                             "--state-timeout", f"{RELAY_TIMEOUT_S:g}"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errs[0],
                            preexec_fn=preexec_die_with_parent())
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--scenario", scenario, "--seed", str(seed),
                             "--link", f"udpout:127.0.0.1:{relay_port}", "--gcs", gcs, "--lockstep",
                             "--lockstep-timeout", f"{RELAY_TIMEOUT_S:g}", *sitl_args,
                             "--parent-pid", str(os.getpid()), "-v"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=errs[1],
                            preexec_fn=preexec_die_with_parent())
    return comp, sitl


def flight_timeouts(sitl_stderr: str, result: dict) -> int:
    """The SITL's lockstep time-outs of states up to the companion's last one (``result["sim_s"]``,
    its result JSON; none: all count). Later ones are the SITL noticing that the companion has
    finished and left, whether they come before the SITL is stopped is a race."""
    flown_us = us_from_s(result["sim_s"]) if "sim_s" in result else 2**63
    return sum(1 for line in sitl_stderr.splitlines()
               if "free-running" in line and (m := _TIMEOUT_T.search(line)) and int(m.group(1)) <= flown_us)
