"""Shared fixtures for the recording tests: synthetic MAVLink traffic, no sockets."""

from __future__ import annotations

import numpy as np
import pytest

from mavlink_defs.recording.synthetic import flight_like_frames, link


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240501)


@pytest.fixture
def packer():
    return link(1, 1)


@pytest.fixture
def telemetry(rng):
    """2 s of PX4-like telemetry: list of (log_time_ns, message, frame_bytes)."""
    return list(flight_like_frames(rng, 2.0, t0_ns=1_000_000_000))
