"""Command-line argument types and output helpers shared by ``companion``, ``sitl`` and ``harness``.

Each ``argparse`` type raises :class:`argparse.ArgumentTypeError`, so a bad value is one usage
line and exit code 2, never a traceback. ``write_json`` treats ``-`` as standard output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

__all__ = ["ArgumentParser", "DIST_NAME", "package_version", "duration_s", "positive_float", "seed", "connection_string",
           "optional_connection_string", "write_json", "SEED_MAX"]

DIST_NAME = "hgdo-flight"          # the distribution name in pyproject.toml
SEED_MAX = 2**32 - 1               # numpy SeedSequence accepts any non-negative int; the scenarios' range

_NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def package_version() -> str:
    """The installed distribution's version (pyproject.toml's ``[project] version``)."""
    try:
        return version(DIST_NAME)
    except PackageNotFoundError:       # a source tree that was never installed
        return "0+unknown"


def _finite(s: str, what: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {s!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{what} must be finite, got {s!r}")
    return v


def duration_s(s: str) -> float:
    """A duration [s]: finite and > 0."""
    v = _finite(s, "a duration")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"a duration must be > 0 s, got {s!r}")
    return v


def positive_float(s: str) -> float:
    """A finite number > 0 (a speed factor, a rate)."""
    v = _finite(s, "the value")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"the value must be > 0, got {s!r}")
    return v


def positive_int(s: str) -> int:
    """An integer >= 1 (a count of runs or flights)."""
    try:
        v = int(s, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a count must be an integer, got {s!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"a count must be at least 1, got {s!r}")
    return v


def seed(s: str) -> int:
    """An RNG seed: an integer in [0, 2**32 - 1]."""
    try:
        v = int(s, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a seed must be an integer, got {s!r}") from None
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"a seed must be in [0, {SEED_MAX}], got {s!r}")
    return v


def connection_string(s: str) -> str:
    """A pymavlink connection string: ``udpin|udpout|udp|udpbcast|tcp|tcpin:HOST:PORT`` with a port
    in [1, 65535], or an existing serial device (optionally ``,BAUD``)."""
    scheme, sep, rest = s.partition(":")
    if sep and scheme in _NET_SCHEMES:
        host, sep2, port = rest.rpartition(":")
        if not sep2 or not host:
            raise argparse.ArgumentTypeError(f"{s!r}: expected {scheme}:HOST:PORT")
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise argparse.ArgumentTypeError(f"{s!r}: port must be an integer in [1, 65535], got {port!r}")
        return s
    device, _, baud = s.partition(",")
    if os.path.exists(device) and not os.path.isdir(device) and (not baud or baud.isdigit()):
        return s
    raise argparse.ArgumentTypeError(
        f"{s!r} is not a connection string: use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
        f"tcpin:HOST:PORT or an existing serial device")


def optional_connection_string(s: str) -> str | None:
    """``none``/``off``/empty → None, else :func:`connection_string`."""
    return None if s.lower() in ("none", "off", "") else connection_string(s)


def write_json(path: str, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically (temp file + rename); ``-`` is stdout."""
    if path == "-":
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
        sys.stdout.flush()
        return
    tmp = f"{path}.tmp{os.getpid()}"
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
    os.replace(tmp, path)
