"""A mission's heartbeat lives as long as its task, whatever its engine does meanwhile (real Redis)."""

from __future__ import annotations

import time
from typing import Any

import redis

from missions import keys
from missions.heartbeat import Beating


def test_the_heartbeat_outlives_its_ttl_while_the_task_runs_and_goes_with_it(
    fleet_redis: redis.Redis, settings: Any
) -> None:
    settings.FLEETDECK_MISSION_HEARTBEAT_TTL_S = 2.0
    with Beating(fleet_redis, "m-beating"):
        time.sleep(3.5)  # longer than the TTL, with no engine refreshing it
        assert fleet_redis.exists(keys.alive("m-beating"))
        assert 0 < fleet_redis.ttl(keys.alive("m-beating")) <= 2
    assert not fleet_redis.exists(keys.alive("m-beating"))
