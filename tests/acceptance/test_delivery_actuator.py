"""Delivery mission in actuator mode over UDP: the checks of ``delivery_checks`` on one flight."""

from __future__ import annotations

import pytest

from tests.acceptance.delivery_checks import *  # noqa: F403  (the shared checks run as this module's tests)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def delivery(flown):
    return flown("delivery-actuator")
