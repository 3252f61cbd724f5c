"""Process-tree helpers for the lifecycle tests (Linux /proc): who descends from whom, and is it gone.

A process is named by (pid, start time) so that a pid the kernel reuses after the process died
is not mistaken for it. A zombie counts as gone: it runs nothing and only waits to be reaped.

Exit deadlines ("gone within 1 s of ...") are a process's own latency; on a loaded machine the
wall clock also counts the time it sat runnable waiting for a CPU. ``wait_gone`` reports that
run-queue wait (``harness.sched``: the kernel's per-thread accounting) beside the wall time,
so a test can hold the process to its bound on the time it was not kept off the CPU.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from harness.sched import run_queue_wait_s

T = TypeVar("T")
POLL_S = 0.02          # wall s between two looks at /proc


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the command name (state, ppid, …, start time at [19]); None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def gone(pid: int) -> bool:
    """``pid`` runs no more: no such process, or a zombie waiting to be reaped."""
    f = _stat(pid)
    return f is None or f[0] == "Z"


def wait_gone(pid: int, timeout_s: float, what: str) -> tuple[float, float]:
    """Poll until ``pid`` is gone, at most ``timeout_s`` wall s (then SIGKILL it, so a failing
    test leaves no orphan, and AssertionError naming ``what``).

    Returns (wall s waited, s of it that ``pid``'s main thread waited for a CPU). The second is
    read while the process still exists (a zombie keeps it: exact for a child not yet reaped; a
    process someone else reaps was last read at most ``POLL_S`` before it vanished).
    """
    t0 = time.monotonic()
    rq0 = rq = run_queue_wait_s(pid) or 0.0
    while True:
        rq = run_queue_wait_s(pid) or rq      # before the state: a zombie's value is final
        if gone(pid):
            return time.monotonic() - t0, rq - rq0
        if time.monotonic() - t0 > timeout_s:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            raise AssertionError(f"{what}: process {pid} still running {timeout_s:g} s later")
        time.sleep(POLL_S)


def descendants(pid: int) -> dict[int, str]:
    """Every live descendant of ``pid`` (children, their children, …) by walking each /proc/*/stat's
    ppid: ``{pid: start time}`` (clock ticks since boot)."""
    parent_of: dict[int, tuple[int, str]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (f := _stat(int(d.name))) is not None and f[0] != "Z":
            parent_of[int(d.name)] = (int(f[1]), f[19])
    out: dict[int, str] = {}
    front = [pid]
    while front:
        p = front.pop()
        for c, (pp, start) in parent_of.items():
            if pp == p and c not in out:
                out[c] = start
                front.append(c)
    return out


def cmdline(pid: int) -> str:
    """The command line of ``pid``, arguments joined by spaces ('' if gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def maps(pid: int, needle: str) -> bool:
    """Has ``pid`` mapped a file whose path contains ``needle`` (a shared library it loaded)?"""
    try:
        return needle in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def stderr_text(pid: int) -> str:
    """What ``pid`` has written to its stderr so far, when that is a file (a launcher's temporary
    file: /proc/PID/fd/2 opens it even when unlinked); '' otherwise."""
    try:
        with open(f"/proc/{pid}/fd/2", "rb") as f:
            return f.read(1 << 20).decode(errors="replace")
    except OSError:
        return ""


def alive(procs: dict[int, str]) -> dict[int, str]:
    """Those of ``procs`` (``{pid: start time}``) still running: same start time, not a zombie."""
    out = {}
    for pid, start in procs.items():
        f = _stat(pid)
        if f is not None and f[0] != "Z" and f[19] == start:
            out[pid] = cmdline(pid)
    return out


def wait_until(pred: Callable[[], T], timeout_s: float, what: str) -> T:
    """Poll ``pred`` until it returns something truthy (returned), at most ``timeout_s`` wall s;
    AssertionError naming ``what`` on the time-out."""
    deadline = time.monotonic() + timeout_s
    while True:
        if v := pred():
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(POLL_S)


def assert_all_gone(procs: dict[int, str], timeout_s: float, after: str) -> None:
    """Every one of ``procs`` ends within ``timeout_s`` wall s; if not, SIGKILL the survivors (a
    failing test leaves no orphans either) and fail with their command lines."""
    deadline = time.monotonic() + timeout_s
    while (left := alive(procs)) and time.monotonic() < deadline:
        time.sleep(POLL_S)
    for pid in left:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    assert not left, f"{len(left)} processes still running {timeout_s:g} s after {after}: " + \
        "; ".join(f"{pid}: {c[:120]}" for pid, c in left.items())
