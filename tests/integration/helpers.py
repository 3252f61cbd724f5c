"""Real processes over loopback UDP: start the SITL, talk to it with pymavlink, with bounded waits."""

from __future__ import annotations

import asyncio
import contextlib
import os
import subprocess
import sys
import tempfile
import time

import pytest

from companion.flight_launch import SITL_START_TIMEOUT_S
from mavlink_defs.mav import connect, mav
from mavlink_defs.proc import stop_process

READY_LINE = b"sitl "        # the SITL's one start-up line (sitl/cli.py _banner): kernels warm, links open


class LinkWaits:
    """Bounded waits built on a ``wait_for(pred, timeout, what)`` and a ``mav`` of the subclass."""

    def wait_type(self, type_: str, timeout: float = 3.0, pred=lambda m: True):
        return self.wait_for(lambda m: m.get_type() == type_ and pred(m), timeout, type_)

    def command(self, cmd: int, *params: float, timeout: float = 2.0):
        p = tuple(params) + (0.0,) * (7 - len(params))
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        return self.wait_type("COMMAND_ACK", timeout, lambda m: m.command == cmd)


class SitlProcess(LinkWaits):
    """``sitl`` started by its command line, offboard link to a client bound on a free port."""

    def __init__(self, *args: str, scenario: str = "delivery", realtime: bool = True) -> None:
        self.client = connect("udpin:127.0.0.1:0", source_system=1, source_component=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.port = self.client.port.getsockname()[1]
        self.stderr = tempfile.TemporaryFile()
        cmd = [sys.executable, "-m", "sitl", "--scenario", scenario,
               "--link", f"udpout:127.0.0.1:{self.port}", "--gcs", "none",
               "--realtime" if realtime else "--lockstep", *args]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self.stderr)
        self.mav = self.client.mav
        self.latest: dict[str, object] = {}
        self.backlog: list = []        # received but not yet consumed by wait_for
        self.wait_ready()

    def wait_ready(self, timeout: float = SITL_START_TIMEOUT_S) -> None:
        """Return once the SITL printed its start-up line (interpreter, imports and kernel warm-up
        done, links open), so a test's own bounds time the SITL's behaviour, not the machine's load.
        A SITL that exits first, or a start-up over ``timeout`` s, fails with its stderr."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(line.startswith(READY_LINE) for line in self._stderr_bytes().splitlines()):
                return
            if self.proc.poll() is not None:
                return                 # exited at start-up: the test's own waits report it with stderr
            time.sleep(0.01)           # poll interval of a bounded wait on a file
        raise AssertionError(f"SITL not ready within {timeout} s: {self.err()[-1500:]}")

    def _stderr_bytes(self) -> bytes:
        """The SITL's stderr so far, read without moving the file offset the child writes at."""
        fd = self.stderr.fileno()
        return os.pread(fd, os.fstat(fd).st_size, 0)

    def err(self) -> str:
        return self._stderr_bytes().decode(errors="replace")

    def recv(self, timeout: float = 0.1, early: bool = False):
        """Messages that arrived within ``timeout`` s (latest of each type kept in ``latest``).

        ``early``: return as soon as something arrived and the socket is drained. Messages a
        ``wait_for`` kept (after its match) come first, so a test mixing the two never reads a stale
        message after a newer one."""
        out, self.backlog = self.backlog, []
        deadline = time.monotonic() + timeout
        while True:
            m = self.client.recv_msg()
            if m is not None:
                if m.get_type() != "BAD_DATA":
                    self.latest[m.get_type()] = m
                    out.append(m)
                continue
            if time.monotonic() >= deadline or (early and out):
                return out
            self.client.select(min(0.01, max(0.0, deadline - time.monotonic())))

    def wait_for(self, pred, timeout: float, what: str):
        """First message satisfying ``pred`` within ``timeout`` s, else AssertionError naming ``what``.

        Messages after the match in the same batch are kept for the next call."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            batch = self.recv(0.05)          # the backlog first
            for i, m in enumerate(batch):
                if pred(m):
                    self.backlog = batch[i + 1:]
                    return m
            assert self.proc.poll() is None, f"SITL exited while waiting for {what}: {self.err()[-1500:]}"
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def heartbeat(self):
        self.mav.heartbeat_send(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def close(self) -> None:
        stop_process(self.proc)
        self.client.close()


def require_module(module: str, requirement: str) -> None:
    """Fail (never skip): the clients are test dependencies, a missing one is a broken install."""
    try:
        __import__(module)
    except ImportError as e:
        pytest.fail(f"{module} not importable ({e}); install the test extra ({requirement})")


async def bounded(aw, timeout: float, what: str):
    """Await ``aw`` within ``timeout`` s, else AssertionError naming ``what``."""
    try:
        return await asyncio.wait_for(aw, timeout)
    except TimeoutError:
        raise AssertionError(f"MAVSDK: {what} did not complete within {timeout} s") from None


async def first_value(gen, pred, timeout: float, what: str):
    """First value of MAVSDK subscription ``gen`` satisfying ``pred``, within ``timeout`` s."""
    async def scan():
        async for v in gen:
            if pred(v):
                return v
    try:
        return await bounded(scan(), timeout, what)
    finally:
        await gen.aclose()


@contextlib.asynccontextmanager
async def mavsdk_autopilot(port: int, sitl: SitlProcess):
    """MAVSDK (native binding) as a ground station on ``udpin://127.0.0.1:port``; yields the autopilot."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as msdk:
        await bounded(msdk.add_any_connection(f"udpin://127.0.0.1:{port}"), 5.0, "add_any_connection")
        system = await bounded(msdk.first_autopilot(timeout_s=10.0), 12.0, "autopilot discovery")
        assert system is not None, f"MAVSDK found no autopilot; SITL stderr: {sitl.err()[-1000:]}"
        yield system


def read_stderr_until(p: subprocess.Popen, text: str, timeout: float, buf: bytearray | None = None) -> bytearray:
    """Read ``p``'s stderr into ``buf`` (a new one if None) until ``text`` appears in what this call
    read, within ``timeout`` s (assertion with the last output otherwise); returns ``buf``."""
    import selectors
    buf = bytearray() if buf is None else buf
    start = len(buf)
    sel = selectors.DefaultSelector()
    sel.register(p.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    while text.encode() not in buf[start:]:
        left = deadline - time.monotonic()
        assert left > 0, f"timed out waiting for {text!r} in stderr: {bytes(buf[-500:])!r}"
        if sel.select(left):
            chunk = os.read(p.stderr.fileno(), 65536)
            assert chunk, f"child closed stderr before {text!r}: {bytes(buf[-500:])!r}"
            buf += chunk
    return buf
