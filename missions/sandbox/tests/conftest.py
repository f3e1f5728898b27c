"""Missions that use no drone: a fleet client on a real Redis database where no bridge runs."""

from __future__ import annotations

import pytest

from fleet.client import FleetClient

#: Redis database of these tests (no bridge writes there).
BARE_DB = 12


@pytest.fixture(scope="module")
def bare_fleet(redis_url: str) -> FleetClient:
    return FleetClient(redis_url.rsplit("/", 1)[0] + f"/{BARE_DB}")
