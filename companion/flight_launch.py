"""Starting the bundled SITL and the impairment proxy for a flight, and waiting for the autopilot (glue).

The SITL is started by its command line (never imported) in its own process group, and dies
with the companion: the flight stops it (SIGTERM, then SIGKILL, the whole group) on every way
out, including SIGTERM of the companion; if the companion is SIGKILLed, the kernel sends the
SITL SIGTERM (``PR_SET_PDEATHSIG``) and the SITL's own ``--parent-pid`` check ends it. A SITL
that exits early is reported as ``SITL exited with code N: <its last stderr lines>``.

Temporary directories are ``companion-<pid>-*``; ``sweep_stale_tmpdirs`` removes those whose
process is gone (a companion that was SIGKILLed cannot clean up after itself).
"""

from __future__ import annotations

from collections.abc import Iterable

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from companion.errors import CompanionError, NoHeartbeat, SitlExited
from mavlink_defs.proc import free_udp_port, preexec_die_with_parent, stop_process
from mavlink_defs.scenario import Scenario

__all__ = ["Sitl", "ImpairProxy", "wait_autopilot", "make_tmpdir", "sweep_stale_tmpdirs",
           "SITL_START_TIMEOUT_S"]

# wall s our own lockstep SITL child waits for an answer before free-running: the SITL's 1 s default
# lets a companion starved of CPU for 1 s (a loaded machine) silently change the run; our child
# cannot outlive us (process group, --parent-pid), so waiting long loses nothing
CHILD_LOCKSTEP_TIMEOUT_S = 60.0
SITL_START_TIMEOUT_S = 120.0   # s: the first run compiles the plant kernels (~30 s cold); a dead SITL is seen at once
TMP_PREFIX = "companion-"


class Sitl:
    """The bundled SITL as a subprocess in its own process group."""

    def __init__(self, scenario: Scenario, port: int, lockstep: bool, seed: int, record: str | None,
                 signing_key: bytes | None = None, gcs: str | None = None, extra: Iterable[str] = ()):
        self.stderr = tempfile.TemporaryFile()
        cmd = [sys.executable, "-m", "sitl", "--scenario", str(scenario.path),
               "--link", f"udpout:127.0.0.1:{port}", "--gcs", gcs or "none",
               "--lockstep" if lockstep else "--realtime", "--seed", str(seed), *extra]
        if record:
            cmd += ["--record", record]
        if lockstep:
            cmd += ["--lockstep-timeout", f"{CHILD_LOCKSTEP_TIMEOUT_S:g}"]
        cmd += ["--parent-pid", str(os.getpid())]      # the SITL exits when we do (even on SIGKILL)
        env = None
        if signing_key is not None:
            from mavlink_defs.signing import KEY_ENV
            env = dict(os.environ, **{KEY_ENV: signing_key.hex()})   # by environment, never on the command line
            cmd += ["--mav-sign-cfg", "1"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self.stderr, env=env, start_new_session=True,
                                     preexec_fn=preexec_die_with_parent())

    def alive(self) -> bool:
        return self.proc.poll() is None

    def runnable(self) -> bool:
        """The SITL has work and waits for a CPU (or is on one): /proc state R. A starved SITL is
        not a stopped one (T) or one that sends nothing while sleeping (S)."""
        try:
            stat = Path(f"/proc/{self.proc.pid}/stat").read_text()
        except OSError:
            return False
        return stat.rsplit(")", 1)[1].split()[0] == "R"

    def stderr_text(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read().decode(errors="replace")[-2000:]

    def exited(self) -> SitlExited:
        """The error for a SITL that is no longer running: its code and last stderr lines."""
        lines = [ln for ln in self.stderr_text().strip().splitlines() if ln.strip()]
        return SitlExited(self.proc.returncode, " | ".join(lines[-3:]) or "(no message)")

    def stop(self) -> int | None:
        """Stop the SITL and anything it started (its process group); its exit code."""
        try:
            os.killpg(self.proc.pid, signal.SIGCONT)    # a stopped SITL could not act on SIGTERM
        except (ProcessLookupError, PermissionError):
            pass
        code = stop_process(self.proc)
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return code


class ImpairProxy:
    """``mavlink_defs.impair`` as a subprocess: the SITL sends to it, it forwards to us (and back)."""

    def __init__(self, spec: str, companion_port: int):
        from mavlink_defs.impair import parse_spec
        parse_spec(spec)                      # a bad spec is a one-line error before anything starts
        self.port = free_udp_port()
        self.proc = subprocess.Popen([sys.executable, "-m", "mavlink_defs.impair", "--listen",
                                      f"127.0.0.1:{self.port}", "--to", f"127.0.0.1:{companion_port}",
                                      "--spec", spec], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, start_new_session=True,
                                     preexec_fn=preexec_die_with_parent())

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, _ = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        try:
            return json.loads(out.decode().strip().splitlines()[-1])
        except (ValueError, IndexError):
            return {}


def wait_autopilot(client, sitl: Sitl | None, url: str, timeout_s: float = 10.0) -> None:
    """Wait (bounded) for the autopilot's heartbeat; a SITL that exits meanwhile is reported at once."""
    if sitl is None:
        client.wait_heartbeat(timeout_s)
        return
    t_give_up = time.monotonic() + SITL_START_TIMEOUT_S
    while True:
        try:     # in short waits, so that a SITL that exits at once (bad configuration) is seen at once
            client.wait_heartbeat(min(0.5, max(0.01, t_give_up - time.monotonic())))
            return
        except CompanionError:
            if not sitl.alive():
                raise sitl.exited() from None
            if time.monotonic() >= t_give_up:
                raise NoHeartbeat(url, SITL_START_TIMEOUT_S) from None


def make_tmpdir() -> str:
    """A new ``companion-<pid>-*`` directory in the system's temporary directory."""
    sweep_stale_tmpdirs()
    return tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-")


def sweep_stale_tmpdirs() -> None:
    """Remove ``companion-<pid>-*`` directories whose process no longer exists."""
    pat = re.compile(rf"^{TMP_PREFIX}(\d+)-")
    for d in Path(tempfile.gettempdir()).glob(f"{TMP_PREFIX}*-*"):
        m = pat.match(d.name)
        if m is None or not d.is_dir():
            continue
        try:
            os.kill(int(m.group(1)), 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (PermissionError, OverflowError):
            pass
