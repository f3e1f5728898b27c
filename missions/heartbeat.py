"""A running mission's heartbeat in Redis (``missions.keys.alive``): set by its worker when it
claims the mission and refreshed every second by a thread of the mission's task (:class:`Beating`)
until the task returns, with a TTL of ``FLEETDECK_MISSION_HEARTBEAT_TTL_S``. The reaper
(:mod:`missions.reaper`) ends a running mission whose key has expired: its worker died, or its host
did.

The thread is the task's, not the engine loop's: a mission starting its sandbox on a loaded host,
or ending (its drones' ``on_end`` can take seconds), is alive all the same, and must not be reaped
for the seconds its engine loop does not tick."""

from __future__ import annotations

import logging
import os
import socket
import threading

import redis
from django.conf import settings

from missions import keys

log = logging.getLogger("missions.heartbeat")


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


#: How often :class:`Beating` refreshes the heartbeat.
BEAT_S = 1.0


class Beating:
    """The mission's heartbeat refreshed every :data:`BEAT_S` while the ``with`` block runs, and
    removed at its end. A failing refresh (Redis away) is logged and tried again."""

    def __init__(self, client: redis.Redis, mission_id: str):
        self._redis = client
        self._mission_id = mission_id
        self._stop = threading.Event()
        name = f"mission-{mission_id}-heartbeat"
        self._thread = threading.Thread(target=self._beat, name=name, daemon=True)

    def __enter__(self) -> Beating:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(BEAT_S + 1)
        try:
            stop(self._redis, self._mission_id)
        except redis.RedisError as exc:  # it expires by itself: the mission has ended anyway
            log.warning("mission %s: could not remove its heartbeat: %s", self._mission_id, exc)

    def _beat(self) -> None:
        while not self._stop.wait(BEAT_S):
            try:
                beat(self._redis, self._mission_id)
            except redis.RedisError as exc:
                log.warning("mission %s: could not refresh its heartbeat: %s", self._mission_id, exc)
