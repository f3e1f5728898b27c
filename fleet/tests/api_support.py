"""Helpers of the API tests; their fixtures are in :mod:`fleet.tests.api_fixtures`.

Drone state is seeded as the bridge seeds it: the real status updater applies schema-valid
messages stamped with the wall clock, and the bridge's own :class:`RedisWriter` writes the records
and telemetry under the contract's keys into the real Redis of the ``redis_url`` fixture. A test
that needs the bridge's answer to a command plays the bridge: :class:`FakeBridgeEnd` pops the
command list and publishes statuses on ``fd:cmd:<droneId>:<cmdId>`` (and its reply list) as the bridge would.
"""

from __future__ import annotations

import json
import threading
from typing import Any

import redis

from agent.protocol import encode, now_ms
from fleet.bridge import keys
from fleet.bridge.counters import Counters
from fleet.bridge.redis_writer import RedisWriter
from fleet.domain.events import CommandSource, LogLine
from fleet.domain.settings import FleetSettings
from fleet.domain.tests import factories
from fleet.domain.updater import StatusUpdater

#: Personas of the permission tests; "nobody" is a logged-in user without a role.
PERSONAS = ("anonymous", "nobody", "viewer", "operator", "admin")


class WallClock:
    """The factories' clock, reading the real time: the API judges timeouts by the wall clock."""

    @property
    def now(self) -> int:
        return now_ms()


class FleetSeed:
    """Feeds messages to a real status updater and writes the result to Redis like the bridge."""

    def __init__(self, client: redis.Redis, **settings: Any):
        self.redis = client
        self.clock = WallClock()
        self.updater = StatusUpdater(FleetSettings(**settings))
        self.events: list[Any] = []

    def telemetry(self, drone_id: str = "drone01", *, flying: bool = False, **overrides: Any) -> dict:
        build = factories.flying if flying else factories.telemetry
        msg = build(self.clock, drone_id, **overrides)
        self.events += self.updater.apply_telemetry(msg)
        self._write(drone_id, msg)
        return msg

    def status(self, drone_id: str, command: str, state: str, **extra: Any) -> None:
        self.events += self.updater.apply_status(
            factories.command_status(self.clock, command, state, drone_id, **extra)
        )
        self._write(drone_id)

    def system(self, drone_id: str, state: str, **extra: Any) -> None:
        self.events += self.updater.apply_status(
            factories.system_status(self.clock, state, drone_id, **extra)
        )
        self._write(drone_id)

    def sensor(self, drone_id: str, kind: str = "temperature", value: Any = 21.5) -> None:
        self.events += self.updater.apply_sensor(factories.sensor(self.clock, kind, value, drone_id))
        self._write(drone_id)

    def command(self, drone_id: str, cmd: str, source: CommandSource, **params: Any) -> None:
        self.events += self.updater.record_command(
            factories.command(self.clock, cmd, drone_id, **params), source
        )
        self._write(drone_id)

    def tick(self, ahead_ms: int) -> None:
        """Run the monitors as if ``ahead_ms`` had passed (drone and sensor timeouts)."""
        self.events += self.updater.tick(self.clock.now + ahead_ms)
        for drone_id in self.updater.drones:
            self._write(drone_id)

    def assign(self, drone_id: str, mission_id: str) -> None:
        self.events += self.updater.assign_mission(drone_id, mission_id)
        self._write(drone_id)

    def save_log(self) -> int:
        """Store the log lines produced so far in the event-log table, as the bridge's ingest
        does (``Ingest._log_row``), and forget them; returns how many."""
        from fleet.bridge.db_writer import ms_to_datetime
        from fleet.models import EventLog

        rows = []
        for event in self.events:
            if not isinstance(event, LogLine):
                continue
            source = event.source
            rows.append(
                EventLog(
                    timestamp=ms_to_datetime(event.at_ms),
                    drone_id=event.drone_id,
                    level=event.level.name,
                    text=event.text,
                    source_kind=str(source.kind) if source else "drone",
                    source_name=source.name if source else event.drone_id,
                    mission_id=source.mission_id if source else None,
                )
            )
        self.events = []
        EventLog.objects.bulk_create(rows)
        return len(rows)

    def _write(self, drone_id: str, telemetry: dict | None = None) -> None:
        writer = RedisWriter(self.redis, Counters())
        writer.start()
        if telemetry is not None:
            writer.put_telemetry(drone_id, encode(telemetry), now_ms())
        writer.put_record(drone_id, json.dumps(self.updater.drones[drone_id].to_record()))
        writer.stop()


class FakeBridgeEnd:
    """The bridge's command end, played by the test: takes the next command the client pushed and
    answers it on ``fd:cmd:<droneId>:<cmdId>`` (and on its reply list when the sender waits) with the given
    statuses (``state``, ``terminal``) pairs."""

    def __init__(self, client: redis.Redis):
        self.redis = client
        self.received: list[dict[str, Any]] = []
        self._thread: threading.Thread | None = None

    def answer(self, statuses: list[tuple[str, bool]], delay_s: float = 0.05) -> None:
        def run() -> None:
            popped = self.redis.brpop([keys.COMMANDS], timeout=10)
            if popped is None:
                return
            item = json.loads(popped[1])
            self.received.append(item)
            message = item["message"]
            for state, terminal in statuses:
                threading.Event().wait(delay_s)
                status = {
                    "droneId": message["droneId"],
                    "timestamp": now_ms(),
                    "cmdId": message["cmdId"],
                    "command": message["cmd"],
                    "state": state,
                    "terminal": terminal,
                }
                self.redis.publish(keys.cmd_channel(message["droneId"], message["cmdId"]), json.dumps(status))
                if item.get("reply") is True:
                    self.redis.rpush(keys.cmd_reply(message["droneId"], message["cmdId"]), json.dumps(status))

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join(15)


def pushed_commands(client: redis.Redis) -> list[dict[str, Any]]:
    """What the fleet client queued for the bridge, oldest first."""
    return [json.loads(raw) for raw in reversed(client.lrange(keys.COMMANDS, 0, -1))]
