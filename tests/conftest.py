"""Shared fixtures: seeded RNG, free UDP ports, a SITL subprocess, a pymavlink test client."""

from __future__ import annotations


import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


from mavlink_defs.proc import free_udp_port  # noqa: E402,F401  (re-exported for tests)
