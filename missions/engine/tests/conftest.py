"""Fixtures of the engine's tests: a fleet that flies (module-wide, reset before each test; a
module's DRONES and SPEEDUP say how many vehicles and how fast), the
bridge's mission-end requests delivered to missions, and (``bare_fleet``) a fleet client on a Redis
with no bridge for missions that never touch a drone."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from missions.engine.tests.flying import SPEEDUP, FlyingFleet
from missions.engine.tests.support import EndRequests, bare_fleet

__all__ = ["bare_fleet"]

#: Redis database of the flying fleet (the bridge tests use 7, the ground examples 8, websockets 5).
FLYING_DB = 11


def _db(redis_url: str, index: int) -> str:
    return redis_url.rsplit("/", 1)[0] + f"/{index}"


@pytest.fixture(scope="module")
def flying(
    redis_url: str, tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest
) -> Iterator[FlyingFleet]:
    count, speedup = getattr(request.module, "DRONES", 3), getattr(request.module, "SPEEDUP", SPEEDUP)
    fleet = FlyingFleet(_db(redis_url, FLYING_DB), tmp_path_factory.mktemp("flying"), count, speedup)
    yield fleet
    fleet.stop()


@pytest.fixture
def fleet(flying: FlyingFleet) -> Iterator[FlyingFleet]:
    """The flying fleet, reset: every drone on the ground, disarmed and free; its processes' logs
    are printed after the test (pytest shows them when it fails)."""
    flying.reset()
    try:
        yield flying
    finally:
        print(flying.outputs())


@pytest.fixture
def end_requests(flying: FlyingFleet) -> Iterator[EndRequests]:
    pump = EndRequests(flying.client)
    yield pump
    pump.close()
