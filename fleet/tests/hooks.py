"""A mission-end hook for the bridge under test: it records each call in Redis for the test."""

from __future__ import annotations

import json
import os

import redis

from fleet.domain.events import MissionEndRequested, event_to_dict

CALLS_KEY = "test:mission_end_calls"


def record_in_redis(event: MissionEndRequested) -> None:
    client = redis.Redis.from_url(os.environ["REDIS_URL"])
    client.rpush(CALLS_KEY, json.dumps(event_to_dict(event)))
