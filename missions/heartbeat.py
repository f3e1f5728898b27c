"""A running mission's heartbeat in Redis (``missions.keys.alive``): set by its worker when it
claims the mission and refreshed every second while it runs (the engine's heartbeat hook), with a
TTL of ``FLEETDECK_MISSION_HEARTBEAT_TTL_S``. The reaper (:mod:`missions.reaper`) ends a running
mission whose key has expired: its worker died, or its host did."""

from __future__ import annotations

import os
import socket

import redis
from django.conf import settings

from missions import keys


def worker_name() -> str:
    """``host:pid`` of this process, as recorded with the mission it claims."""
    return f"{socket.gethostname()}:{os.getpid()}"


def beat(client: redis.Redis, mission_id: str) -> None:
    client.set(
        keys.alive(mission_id), worker_name(), ex=max(1, round(settings.FLEETDECK_MISSION_HEARTBEAT_TTL_S))
    )


def alive(client: redis.Redis, mission_ids: list[str]) -> dict[str, bool]:
    """Whether each mission's heartbeat is there, in one round trip."""
    with client.pipeline(transaction=False) as pipe:
        for mission_id in mission_ids:
            pipe.exists(keys.alive(mission_id))
        return dict(zip(mission_ids, (bool(n) for n in pipe.execute()), strict=True))


def stop(client: redis.Redis, mission_id: str) -> None:
    client.delete(keys.alive(mission_id))
