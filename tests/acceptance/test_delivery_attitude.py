"""Delivery mission in attitude mode over UDP: the checks of ``delivery_checks`` on one flight."""

from __future__ import annotations

import pytest

from tests.acceptance.delivery_checks import *

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def delivery(flown):
    return flown("delivery-attitude")
