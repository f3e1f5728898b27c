"""The missions' live events: their one declaration, and how they are published.

Every event is a JSON object with ``missionId`` and ``kind``; the fields of each kind are
:data:`EVENT_FIELDS` (times are ms since the epoch, as everywhere on the websocket). Events are
published on the Redis channel ``missions.keys.LIVE`` as a JSON list, only once what they describe is
committed to the database, and the ``/ws/missions`` websocket (:mod:`missions.consumers`) forwards
them as ``{"type": "missions", "events": [...]}`` frames.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from typing import Any

import redis

from missions import keys

log = logging.getLogger("missions.live")

#: The fields of each kind of event, besides ``missionId`` and ``kind``.
EVENT_FIELDS: dict[str, tuple[str, ...]] = {
    # status: pending (created), running (its code started), then its final status with the cause.
    "status": ("atMs", "status", "cause", "detail", "line"),
    "log": ("atMs", "subroutine", "text"),
    "trace": ("atMs", "line", "subroutine", "blockId"),
    "drones": ("atMs", "active", "used"),
    "plugins": ("atMs", "plugins"),
    # pause, resume, cancel: requested through the API by ``by`` (a user name).
    "pause": ("atMs", "by"),
    "resume": ("atMs", "by"),
    "cancel": ("atMs", "by"),
}


def event(mission_id: str, kind: str, **fields: Any) -> dict[str, Any]:
    """One live event; a field its kind does not declare (or a missing one) is a bug."""
    declared = EVENT_FIELDS[kind]
    if set(fields) != set(declared):
        raise ValueError(f"a {kind} event has the fields {declared}, not {sorted(fields)}")
    return {"missionId": mission_id, "kind": kind, **fields}


def publish(client: redis.Redis, events: Iterable[dict[str, Any]]) -> None:
    """Publish ``events`` in one message; a Redis failure is logged, never raised (the events are
    in the database, which pages read again when their stream says it was interrupted)."""
    batch = list(events)
    if not batch:
        return
    try:
        client.publish(keys.LIVE, json.dumps(batch, separators=(",", ":")))
    except redis.RedisError as exc:
        log.warning("could not publish %d mission events: %s", len(batch), exc)
