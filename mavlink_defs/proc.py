"""Process and port helpers shared by the launchers, the benchmarks and the tests (glue).

A side starts the other by its command line (never by import); these are the things every
such launcher needs: a free loopback UDP port, a stop that asks first and kills if ignored,
children that die with their parent, and SIGTERM / SIGINT as an exception that unwinds
(``finally`` blocks stop the children and finish the files).

Parent death: on Linux a child asks the kernel for SIGTERM when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), so even a SIGKILLed parent leaves no orphan. The request is kept
across ``exec`` and tied to the parent *thread* that started the child: start children from
the main thread (or from a thread that lives as long as the process).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import ctypes
import os
import signal
import socket
import subprocess
import sys

__all__ = ["free_udp_port", "stop_process", "parent_death_signal", "die_with_parent",
           "preexec_die_with_parent", "Stopped", "stop_on_signals"]

_PR_SET_PDEATHSIG = 1      # <linux/prctl.h>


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


def parent_death_signal(signum: int = signal.SIGTERM) -> bool:
    """Linux: have the kernel send this process ``signum`` when its parent dies (PR_SET_PDEATHSIG).

    Returns whether it was armed (False elsewhere, or if libc refused)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def die_with_parent(parent: int) -> None:
    """This process gets SIGTERM when process ``parent`` (its parent) dies, and exits at once
    (code 1) if it already has: the parent may die before the request is armed."""
    parent_death_signal(signal.SIGTERM)
    if os.getppid() != parent:
        os._exit(1)


def preexec_die_with_parent() -> Callable[[], None]:
    """A ``Popen(preexec_fn=...)`` that makes the child die with the calling process."""
    parent = os.getpid()
    return lambda: die_with_parent(parent)


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGINT received (raised by ``stop_on_signals``'s handler in the main thread).

    A ``KeyboardInterrupt``, so code that already unwinds on Ctrl-C unwinds on SIGTERM too."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        """The signal's name, e.g. ``"SIGTERM"``."""
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """The shell's code for death by this signal: 128 + its number."""
        return 128 + self.signum


def stop_on_signals(signums: Iterable[int] = (signal.SIGTERM, signal.SIGINT)) -> None:
    """Make ``signums`` raise ``Stopped`` in the main thread. Only the first one raises: later ones
    are ignored, so they cannot break the clean-up the first one started."""
    sigs = tuple(signums)

    def _handler(signum, frame):
        for s in sigs:
            signal.signal(s, signal.SIG_IGN)
        raise Stopped(signum)
    for s in sigs:
        signal.signal(s, _handler)
