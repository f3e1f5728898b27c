"""The fleet client: how the ground (REST API, Celery mission workers) reaches the drones.

Backed by Redis only (docs/ground-contract.md): it reads what the bridge writes and queues commands
for the bridge to publish, so no caller ever opens a ROS 2 node. Synchronous redis-py; one client
per thread or process (redis-py connection pools are thread-safe, pub/sub objects are not shared).
"""

from __future__ import annotations

import json
import logging
import os
import time
import uuid
from dataclasses import dataclass
from typing import Any, Literal

import redis

from agent.protocol import codec
from fleet.bridge import keys
from fleet.domain import errors
from fleet.domain.admission import check_command
from fleet.domain.drone import Drone
from fleet.domain.events import CommandSource
from fleet.domain.mission_end import EndRequest, MalformedEndRequest
from fleet.domain.settings import FleetSettings
from fleet.redis_values import text, texts

log = logging.getLogger("fleet.client")

#: Entries one read of a mission's end stream returns at most (the next read goes on after them).
END_REQUESTS_PER_READ = 100


@dataclass
class DroneView:
    """A drone as the bridge last wrote it: the record with its latest telemetry folded in."""

    drone: Drone
    telemetry: dict[str, Any] | None


class BridgeTimeout(TimeoutError):
    """The bridge did not answer a request in time (is ``manage.py fleet_bridge`` running?)."""


class BridgeNotRunning(RuntimeError):
    """No bridge heartbeat in Redis: a queued command would wait there with nobody to send it."""


_ERRORS: dict[str, type[errors.FleetDomainError]] = {
    cls.code: cls
    for cls in (
        errors.DroneNotFound,
        errors.DroneConflict,
        errors.DroneTimedOut,
        errors.DroneInErrorState,
        errors.DroneInManualMode,
        errors.DroneAssignedToMission,
        errors.DroneNotInMission,
        errors.DroneNotAssignable,
        errors.DroneNotForgettable,
    )
}


def _default_redis_url() -> str:
    from django.conf import settings
    from django.core.exceptions import ImproperlyConfigured

    try:
        return settings.REDIS_URL
    except ImproperlyConfigured:  # Django not configured: a plain script without settings
        return os.environ.get("REDIS_URL", "redis://127.0.0.1:6379/0")


class FleetClient:
    def __init__(self, redis_url: str | None = None, *, settings: FleetSettings | None = None):
        self.redis = redis.Redis.from_url(redis_url or _default_redis_url(), decode_responses=True)
        self.settings = settings if settings is not None else FleetSettings.from_environ(os.environ)

    # -- reading -------------------------------------------------------------------------------

    def drone_ids(self) -> list[str]:
        return sorted(text(member) for member in self.redis.smembers(keys.DRONES))

    def drone(self, drone_id: str) -> DroneView | None:
        raw, telem = texts(self.redis.mget([keys.record(drone_id), keys.telem(drone_id)]))
        return None if raw is None else self._view(raw, telem)

    def drones(self) -> list[DroneView]:
        ids = self.drone_ids()
        if not ids:
            return []
        values = texts(self.redis.mget([k for d in ids for k in (keys.record(d), keys.telem(d))]))
        views = (
            self._view(raw, values[i + 1]) for i in range(0, len(values), 2) if (raw := values[i]) is not None
        )
        return [v for v in views if v is not None]

    @staticmethod
    def _view(raw: str, telem_raw: str | None) -> DroneView:
        """The record holds no telemetry and is rewritten only when the drone's info changes;
        the telemetry, and ``lastMessage`` from its receipt, come from the telemetry key, written
        on every message (a record an earlier version wrote may still hold a stale ``telem``)."""
        drone = Drone.from_record(json.loads(raw))
        telemetry = drone.telemetry
        if telem_raw is not None:
            telemetry = json.loads(telem_raw)
            received = telemetry.pop("receivedMs", None)
            drone.telemetry = telemetry
            if isinstance(received, int) and received > (drone.last_message_ms or 0):
                drone.last_message_ms = received
        return DroneView(drone, telemetry)

    def next_telemetry(self, drone_id: str, timeout_s: float) -> dict[str, Any] | None:
        """The drone's next telemetry message, or ``None`` after ``timeout_s``."""
        with self.redis.pubsub(ignore_subscribe_messages=True) as pubsub:
            pubsub.subscribe(keys.telem_channel(drone_id))
            message = self._next(pubsub, time.monotonic() + timeout_s)
            return None if message is None else json.loads(message["data"])

    def counters(self) -> dict[str, int]:
        return {text(k): int(v) for k, v in self.redis.hgetall(keys.COUNTERS).items()}

    def bridge_alive(self) -> bool:
        return bool(self.redis.exists(keys.ALIVE))

    # -- commanding ----------------------------------------------------------------------------

    def send_command(
        self,
        drone_id: str,
        body: dict[str, Any],
        source: CommandSource,
        *,
        reply: bool = False,
        require_bridge: bool = False,
    ) -> str:
        """Validate, admit and queue a command for the bridge; returns its ``cmdId``. With
        ``reply``, the bridge also RPUSHes every status about it to ``keys.cmd_reply(droneId, cmdId)``.
        Raises ``ProtocolError`` (400), then with ``require_bridge`` ``BridgeNotRunning`` (503),
        then ``DroneNotFound`` (404), ``DroneConflict`` (409)."""
        codec.validate_command(body, body_only=True)
        # The drone and the bridge's heartbeat in one round trip: this is the command's hot path.
        names = [keys.record(drone_id), keys.telem(drone_id)]
        raw, telem, *alive = texts(self.redis.mget([*names, keys.ALIVE] if require_bridge else names))
        if require_bridge and alive[0] is None:
            raise BridgeNotRunning("no heartbeat of the fleet bridge in Redis")
        view = None if raw is None else self._view(raw, telem)
        now = codec.now_ms()
        check_command(
            drone_id,
            None if view is None else view.drone,
            body,
            source,
            now_ms=now,
            drone_timeout_ms=self.settings.drone_timeout_ms,
        )
        cmd_id = body.get("cmdId") or uuid.uuid4().hex
        # Valid by construction: a valid body, a known drone's id, a time, a hex cmdId (the
        # bridge validates every message it takes off the queue again before it is sent).
        message = {**body, "droneId": drone_id, "timestamp": now, "cmdId": cmd_id}
        envelope: dict[str, Any] = {"message": message, "source": _source_body(source)}
        if not reply:
            self.redis.lpush(keys.COMMANDS, json.dumps(envelope))
            return cmd_id
        envelope["reply"] = True
        pipe = self.redis.pipeline(transaction=False)
        # A cmdId used again (a client's retry) must not find the earlier command's statuses.
        pipe.delete(keys.cmd_reply(drone_id, cmd_id))
        pipe.lpush(keys.COMMANDS, json.dumps(envelope))
        pipe.execute()
        return cmd_id

    def send_and_wait(
        self,
        drone_id: str,
        body: dict[str, Any],
        source: CommandSource,
        until: Literal["start", "end"],
        timeout_s: float,
        *,
        require_bridge: bool = False,
    ) -> tuple[str, dict[str, Any] | None]:
        """Send and wait for the command's first status (``until="start"``: start, queued, or an
        immediate success/failure) or its terminal one (``"end"``). Returns the cmdId and that
        status (with ``terminal``), or ``None`` on timeout. A command the bridge could not publish
        within its time to live (``FLEETDECK_COMMAND_TTL_MS``: it was down) is answered with a
        ``failure`` whose ``reason`` is ``expired`` and ``notSent`` is true; one the drone refused
        as too old, with ``expired`` or ``clock_skew`` from the agent.

        The statuses come on the command's own reply list, not by pub/sub: nothing can be missed
        between sending and listening, and no connection is opened per command (a subscription
        costs a connection of its own, with its handshake, TLS and AUTH included)."""
        if until not in ("start", "end"):
            raise ValueError(f"until must be 'start' or 'end', not {until!r}")
        cmd_id = body.get("cmdId") or uuid.uuid4().hex
        self.send_command(
            drone_id, {**body, "cmdId": cmd_id}, source, reply=True, require_bridge=require_bridge
        )
        reply = keys.cmd_reply(drone_id, cmd_id)
        deadline = time.monotonic() + timeout_s
        while (raw := self._pop(reply, deadline)) is not None:
            status = json.loads(raw)
            if until == "start" or status.get("terminal"):
                return cmd_id, status
        return cmd_id, None

    # -- missions ------------------------------------------------------------------------------

    def assign_mission(self, drone_id: str, mission_id: str, timeout_s: float = 5.0) -> None:
        """Give the drone to a mission (raises ``DroneNotFound`` / ``DroneNotAssignable``)."""
        self._request("assign", drone_id, {"missionId": mission_id}, timeout_s)

    def release_mission(self, drone_id: str, mission_id: str, timeout_s: float = 5.0) -> None:
        """The mission gives the drone back (raises ``DroneNotInMission``)."""
        self._request("release", drone_id, {"missionId": mission_id}, timeout_s)

    def read_end_requests(
        self, mission_id: str, after: str = "0", timeout_s: float = 1.0
    ) -> tuple[list[EndRequest], str]:
        """The fleet's requests to end the mission written after the stream id ``after`` (``"0"``:
        from the start of the mission's stream, so that a request written before anyone read is
        still found), waiting up to ``timeout_s`` for one; returns them, oldest first, and the id
        to read after next time. An entry that is not an end request is skipped, counted in
        ``keys.MISSION_COUNTERS`` (``end_requests.malformed``) and logged. Raises
        ``redis.RedisError`` when Redis cannot be reached."""
        key = keys.mission_end(mission_id)
        deadline = time.monotonic() + timeout_s
        while True:
            # Blocks of at most a second (the socket timeout, as in _pop); never 0 (for ever).
            left_ms = int(min(deadline - time.monotonic(), 1.0) * 1000)
            block = left_ms if left_ms >= 1 else None
            # [[stream, [(entry id, fields), ...]]] for the one stream, typed loosely by redis-py.
            answer: Any = self.redis.xread({key: after}, count=END_REQUESTS_PER_READ, block=block)
            if answer or block is None:
                break
        entries: list[tuple[str, dict[str, str]]] = answer[0][1] if answer else []
        requests = []
        for entry_id, fields in entries:
            try:
                request = EndRequest.from_fields(fields)
                if request.mission_id != mission_id:
                    raise MalformedEndRequest(f"it names mission {request.mission_id!r}")
                requests.append(request)
            except MalformedEndRequest as exc:
                self.redis.hincrby(keys.MISSION_COUNTERS, "end_requests.malformed", 1)
                log.error("mission %s: skipped end request %s of %s: %s", mission_id, entry_id, key, exc)
        return requests, entries[-1][0] if entries else after

    # -- the fleet -----------------------------------------------------------------------------

    def forget_drone(self, drone_id: str, source: CommandSource, *, timeout_s: float = 5.0) -> None:
        """Remove a drone that has timed out and that no mission holds (raises ``DroneNotFound``,
        ``DroneNotForgettable``; ``BridgeNotRunning`` before asking a bridge that is not there).
        Its next message, if one ever comes, registers it anew."""
        if self.redis.get(keys.ALIVE) is None:
            raise BridgeNotRunning("no heartbeat of the fleet bridge in Redis")
        self._request("forget", drone_id, {"source": _source_body(source)}, timeout_s)

    def _request(self, op: str, drone_id: str, fields: dict[str, Any], timeout_s: float) -> None:
        reply = keys.reply(uuid.uuid4().hex)
        body = {"op": op, "droneId": drone_id, **fields, "reply": reply}
        self.redis.lpush(keys.REQUESTS, json.dumps(body))
        answer = self._pop(reply, time.monotonic() + timeout_s)
        if answer is None:
            raise BridgeTimeout(f"the bridge did not answer {op} {drone_id} in {timeout_s}s")
        result = json.loads(answer)
        if result.get("ok"):
            return
        error = result.get("error") or {}
        cls = _ERRORS.get(str(error.get("code")), errors.DroneConflict)
        data = {k: v for k, v in error.items() if k not in ("code", "detail", "droneId")}
        raise cls(error.get("detail", f"{op} refused"), drone_id=error.get("droneId", drone_id), **data)

    # -- internals -----------------------------------------------------------------------------

    def _pop(self, key: str, deadline: float) -> str | None:
        """The next item of a reply list, or None at ``deadline``. BLPOPs of at most a second: a
        longer one would outlast redis-py's default socket timeout (5 s) and fail as a lost Redis."""
        while (left := deadline - time.monotonic()) > 0:
            item = self.redis.blpop([key], timeout=max(0.01, min(left, 1.0)))  # 0 would block for ever
            if item is not None:
                return text(item[1])
        return None

    @staticmethod
    def _next(pubsub: redis.client.PubSub, deadline: float) -> dict[str, Any] | None:
        while (left := deadline - time.monotonic()) > 0:
            message = pubsub.get_message(timeout=min(left, 1.0))
            if message is not None and message["type"] == "message":
                return message
        return None


def _source_body(source: CommandSource) -> dict[str, Any]:
    """A command source as the bridge reads it (``fleet.bridge.ingest.source_from_dict``)."""
    return {"kind": str(source.kind), "name": source.name, "missionId": source.mission_id}
