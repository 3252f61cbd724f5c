"""Process and port helpers shared by the launchers, the benchmarks and the tests (glue).

A side starts the other by its command line (never by import); these are the two things every
such launcher needs: a free loopback UDP port, and a stop that asks first and kills if ignored.
"""

from __future__ import annotations

import signal
import socket
import subprocess

__all__ = ["free_udp_port", "stop_process"]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bind port 0, read it, release it)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> int:
    """SIGTERM, wait up to ``timeout_s``, then SIGKILL; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
