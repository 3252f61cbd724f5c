"""The kernel's scheduler accounting (Linux /proc/<pid>/schedstat): how long a thread waited for a CPU.

On a loaded machine a process's deadlines and rates in wall time also count the time it sat
runnable while other processes had the CPUs. The run-queue wait separates that out, so a harness
or test can judge a process on the time it was not kept off the CPU.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["run_queue_wait_s"]


def run_queue_wait_s(pid: int | None = None) -> float | None:
    """Wall s [s] the main thread of ``pid`` (default: the calling thread) has spent runnable but
    waiting for a CPU since it started (second field of schedstat; a zombie keeps it until
    reaped); None when there is no such process or no schedstat (not Linux)."""
    path = Path("/proc/thread-self/schedstat" if pid is None else f"/proc/{pid}/schedstat")
    try:
        return int(path.read_text().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return None
