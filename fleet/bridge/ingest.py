"""The ingest thread: the one thread that touches the :class:`StatusUpdater`.

ROS 2 callbacks, the command pump and the monitor only queue work here; this thread verifies each
message's envelope (fleet/bridge/auth.py: only a known drone's signed messages get further),
decodes it, applies it, and turns what changed into writes: the drone's telemetry and record to Redis,
every event to ``fd:events`` (and command statuses to ``fd:cmd:<droneId>:<cmdId>``, and to the command's
reply list when its sender waits), log lines and telemetry history to the database, mission-end
requests (and the sensors a mission's drone lost) to the mission's end stream and the configured hook.
"""

from __future__ import annotations

import collections
import json
import logging
import queue
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from typing import Any, cast

from agent.protocol import codec, freshness, schemas
from agent.protocol.signing import Refused
from fleet.bridge import cdr, intake, keys
from fleet.bridge.auth import BridgeAuth
from fleet.bridge.counters import Counters, RateLimitedLog
from fleet.bridge.db_writer import DbWriter, ms_to_datetime
from fleet.bridge.hooks import HookRunner
from fleet.bridge.redis_writer import RedisWriter
from fleet.domain import mission_end
from fleet.domain.errors import CommandNotAdmitted, FleetDomainError, MessageRejected
from fleet.domain.events import (
    GROUND_SOURCE,
    CommandSource,
    CommandUpdate,
    CriticalBatteryReturn,
    Event,
    LiveStateRebuilt,
    LogLine,
    MissionEndRequested,
    SensorLost,
    SourceKind,
    event_to_dict,
)
from fleet.domain.settings import GROUND_CLOCK_TOLERANCE_MS
from fleet.domain.updater import StatusUpdater

log = logging.getLogger("fleet.bridge.ingest")

#: Who caused the events of one piece of work, for log lines without a command source:
#: (source_kind, source_name, mission_id).
Origin = tuple[str, str, str | None]
_STOP = ("stop",)
#: Put on the main queue after an urgent item, so that an idle ingest thread wakes up for it.
_WAKE = ("wake",)
#: Commands whose sender waits on their reply list, at most (the oldest is forgotten first: its
#: waiter has long timed out, ``FLEETDECK_CMD_WAIT_MAX_S`` is 60 s).
MAX_WAITED = 10_000
_DRONE_ID = re.compile(schemas.DRONE_ID_PATTERN)
#: How often the keystore is checked for rotated or revoked drone keys.
KEY_REFRESH_S = 5.0
#: Telemetry that waited longer than this in the queue is dropped (counted as ``late``) before any
#: work is spent on it. A bridge short of CPU (1,000 drones at 5 Hz beside a browser on 2 cores)
#: otherwise fell further behind every second, until every message it reached was older than the
#: 30 s freshness window and dropped as ``stale`` after its signature was checked: the live view
#: received nothing at all while the bridge ran flat out. Shedding the late ones keeps what it
#: does handle recent; the drones' next samples replace what is lost.
TELEMETRY_MAX_WAIT_MS = 2_000


def _command_name(message: Any) -> tuple[str, str] | None:
    """(droneId, cmdId) of a command message as it came, or None when it lacks either or they
    could not name its channel and reply list (``keys.cmd_channel``)."""
    if not isinstance(message, dict):
        return None
    drone_id, cmd_id = message.get("droneId"), message.get("cmdId")
    if not isinstance(drone_id, str) or not isinstance(cmd_id, str):
        return None
    if not _DRONE_ID.search(drone_id) or not 0 < len(cmd_id) <= schemas.CMD_ID["maxLength"]:
        return None
    try:
        codec.check_values(cmd_id)  # a lone surrogate cannot be written to Redis
    except codec.ProtocolError:
        return None
    return drone_id, cmd_id


def source_from_dict(data: Any) -> CommandSource:
    """The ``source`` of a queued command, as the fleet client writes it."""
    if not isinstance(data, dict) or not isinstance(data.get("name"), str):
        raise ValueError(f"source must be an object with kind and name, not {data!r}")
    return CommandSource(SourceKind(str(data.get("kind"))), data["name"], data.get("missionId"))


def dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))


class Ingest:
    def __init__(
        self,
        updater: StatusUpdater,
        redis_writer: RedisWriter,
        db_writer: DbWriter,
        hooks: HookRunner | None,
        counters: Counters,
        *,
        auth: BridgeAuth,
        publish_command: Callable[[str], None],
        history_interval_ms: int = 1000,
        max_backlog: int = 200_000,
        telemetry_max_wait_ms: int = TELEMETRY_MAX_WAIT_MS,
    ):
        self.updater = updater
        self._redis = redis_writer
        self._db = db_writer
        self._hooks = hooks
        self._counters = counters
        self._auth = auth
        self._keys_checked = time.monotonic()
        self._publish_command = publish_command
        self._history_interval = history_interval_ms
        self._max_backlog = max_backlog
        self._telemetry_max_wait_ms = telemetry_max_wait_ms
        self._queue: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        #: Commands, mission requests and the drones' statuses: handled before the next queued
        #: message, so that an operator's command never waits behind a backlog of telemetry, nor
        #: does the answer to it (a status is what ``?wait=`` and a mission's next step wait for).
        #: Taking a status ahead of older telemetry changes nothing DDS guarantees: samples of
        #: two topics come in no particular order, and the updater stamps both with its own clock.
        self._urgent: collections.deque[tuple[Any, ...]] = collections.deque()
        #: (droneId, cmdId) of commands whose statuses also go to their reply list
        #: (``keys.cmd_reply``), oldest first.
        self._waited: collections.OrderedDict[tuple[str, str], None] = collections.OrderedDict()
        self._written: dict[str, int] = {}
        self._last_history: dict[str, int] = {}
        self._drops = RateLimitedLog(log)
        self._thread = threading.Thread(target=self._run, name="ingest", daemon=True)
        self._handlers: dict[str, Callable[..., None]] = {
            "telemetry": self._on_telemetry,
            "status": self._on_status,
            "sensor": self._on_sensor,
            "command": self._on_command,
            "request": self._on_request,
            "tick": self._on_tick,
            "rebuild": self._on_rebuild,
        }

    # -- producers (any thread; never block) -----------------------------------------------------

    def submit_message(self, kind: str, payload: bytes) -> None:
        """A serialized ROS 2 ``String`` of ``kind``; stamped with the ground's receive time here."""
        received_ms = time.time_ns() // 1_000_000
        self._counters.incr(f"received.{kind}")
        if self._queue.qsize() >= self._max_backlog:  # an urgent item counts by its _WAKE
            self._counters.incr(f"dropped.{kind}.backlog")
            self._drops.log(logging.ERROR, "backlog", f"ingest backlog of {self._max_backlog} full: dropping")
            return
        if kind == "status":
            self._submit_urgent((kind, payload, received_ms))
        else:
            self._queue.put((kind, payload, received_ms))

    def submit_command(self, payload: Any) -> None:
        self._submit_urgent(("command", payload))

    def submit_request(self, payload: Any) -> None:
        self._submit_urgent(("request", payload))

    def _submit_urgent(self, item: tuple[Any, ...]) -> None:
        self._urgent.append(item)
        self._queue.put(_WAKE)

    def submit_tick(self) -> None:
        self._queue.put(("tick",))

    def submit_rebuild(self) -> None:
        """Redis lost the live state: write every drone again (from the redis writer's thread)."""
        self._submit_urgent(("rebuild",))

    def backlog(self) -> int:
        return self._queue.qsize()

    # -- lifecycle -------------------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Process what is queued, then stop."""
        self._queue.put(_STOP)
        self._thread.join(timeout_s)

    def restore(self, records: Iterable[dict[str, Any]]) -> None:
        """Before :meth:`start`: reload the drones a previous bridge wrote."""
        self.updater.restore(records)
        for drone_id, drone in self.updater.drones.items():
            self._written[drone_id] = drone.revision

    def _run(self) -> None:
        urgent = self._urgent
        while (item := self._queue.get()) is not _STOP:
            while urgent:
                self._handle(urgent.popleft())
            if item is not _WAKE:
                self._handle(item)
        while urgent:
            self._handle(urgent.popleft())

    def _handle(self, item: tuple[Any, ...]) -> None:
        try:
            self._handlers[item[0]](*item[1:])
        except Exception:  # never let one message end the bridge; count and log it in full
            self._counters.incr(f"errors.{item[0]}")
            self._drops.log(
                logging.ERROR, f"crash-{item[0]}", f"internal error handling {item[0]}", exc_info=True
            )

    # -- messages from the drones ----------------------------------------------------------------

    def _drop(self, kind: str, reason: str, detail: str, drone_id: str | None = None) -> None:
        self._counters.incr(f"dropped.{kind}.{reason}")
        who = f"{drone_id} - " if drone_id else ""
        self._drops.log(
            logging.WARNING, f"{kind}.{reason}", f"{who}dropped {kind} message ({reason}): {detail}"
        )

    def _decode(self, kind: str, payload: bytes) -> tuple[str, dict[str, Any]] | None:
        """The body and the validated message of a payload, or None when it is dropped: its
        envelope is verified first (agent/protocol/signing.py), nothing of it is read before."""
        try:
            opened = self._auth.open(kind, cdr.data_of(payload))
        except Refused as exc:
            self._drop(kind, exc.reason, exc.detail[:300], exc.key_id)
            return None
        except intake.Dropped as exc:
            self._drop(kind, exc.reason, exc.detail[:300])
            return None
        try:
            raw = cdr.text_of(opened.body)
            msg = intake.decode(kind, raw)
            self._auth.accepted(opened, msg["droneId"])
        except intake.Dropped as exc:
            self._drop(kind, exc.reason, exc.detail[:300], exc.drone_id or opened.key.owner)
            return None
        except Refused as exc:
            self._drop(kind, exc.reason, exc.detail[:300], opened.key.owner)
            return None
        return raw, msg

    def _apply(
        self, kind: str, msg: dict[str, Any], apply: Callable[[dict[str, Any]], list[Event]]
    ) -> list[Event] | None:
        try:
            return apply(msg)
        except MessageRejected as exc:
            self._drop(kind, exc.code, exc.detail, msg.get("droneId"))
            return None

    def _on_telemetry(self, payload: bytes, received_ms: int) -> None:
        waited_ms = time.time_ns() // 1_000_000 - received_ms
        if waited_ms > self._telemetry_max_wait_ms:
            self._drop("telemetry", "late", f"waited {waited_ms} ms in the bridge's queue")
            return
        decoded = self._decode("telemetry", payload)
        if decoded is None:
            return
        raw, msg = decoded
        events = self._apply("telemetry", msg, self.updater.apply_telemetry)
        if events is None:
            return
        drone_id = msg["droneId"]
        self._redis.put_telemetry(drone_id, raw, received_ms)
        if received_ms - self._last_history.get(drone_id, -(2**62)) >= self._history_interval:
            self._last_history[drone_id] = received_ms
            mission = self.updater.drones[drone_id].mission_id
            self._db.put_sample(drone_id, msg["timestamp"], mission, raw)
        self._after((drone_id,), events, ("drone", drone_id, None))

    def _on_status(self, payload: bytes, received_ms: int) -> None:
        decoded = self._decode("status", payload)
        if decoded is None:
            return
        msg = decoded[1]
        events = self._apply("status", msg, self.updater.apply_status)
        if events is None:
            return
        drone_id = msg["droneId"]
        # A status moves lastMessage without always bumping the revision: rewrite the record.
        self._written.pop(drone_id, None)
        self._after((drone_id,), events, ("drone", drone_id, None), status=msg)

    def _on_sensor(self, payload: bytes, received_ms: int) -> None:
        decoded = self._decode("sensor", payload)
        if decoded is None:
            return
        msg = decoded[1]
        events = self._apply("sensor", msg, self.updater.apply_sensor)
        if events is None:
            return
        drone_id = msg["droneId"]
        # Sensor values change without a revision bump; the record carries them (sensor_data()).
        self._written.pop(drone_id, None)
        self._after((drone_id,), events, ("drone", drone_id, None))

    # -- the ground's own work -------------------------------------------------------------------

    def _on_tick(self) -> None:
        if time.monotonic() - self._keys_checked >= KEY_REFRESH_S:
            self._keys_checked = time.monotonic()
            self._auth.keyring.refresh()
        events = self.updater.tick()
        self._after(list(self.updater.drones), events, ("ground", "monitor", None))

    def _on_rebuild(self) -> None:
        """Every drone's record and latest telemetry, as the updater holds them, back into Redis
        (and into the fleet set); then ``LiveStateRebuilt``, for readers of Redis to read again."""
        for drone_id, drone in self.updater.drones.items():
            telemetry = None
            if drone.telemetry is not None:
                telemetry = (dumps(drone.telemetry), drone.last_message_ms or codec.now_ms())
            self._redis.put_state(drone_id, dumps(drone.to_record()), telemetry)
            self._written[drone_id] = drone.revision
        event = LiveStateRebuilt(codec.now_ms(), len(self.updater.drones))
        self._redis.put_publish(keys.EVENTS, dumps(event_to_dict(event)))
        log.warning("wrote the live state of %d drone(s) to Redis again", event.drones)

    def _on_command(self, payload: Any) -> None:
        message = payload.get("message") if isinstance(payload, dict) else None
        name = _command_name(message)
        if name is not None and payload.get("reply") is True:
            self._waited[name] = None
            if len(self._waited) > MAX_WAITED:
                (drone_id, cmd_id), _ = self._waited.popitem(last=False)
                self._drop(
                    "command", "wait_forgotten", f"{cmd_id}: statuses no longer to its reply list", drone_id
                )
        try:
            message = codec.validate_command(message)
            source = source_from_dict(payload.get("source"))
        except (codec.ProtocolError, ValueError) as exc:
            self._drop("command", "invalid", str(exc)[:300])
            self._fail_command(message, f"invalid command: {exc}")
            return
        self._send(message, source)

    def _send(self, message: dict[str, Any], source: CommandSource) -> None:
        drone_id = message["droneId"]
        origin = (str(source.kind), source.name, source.mission_id)
        stale = freshness.staleness(
            message,
            codec.now_ms(),
            ttl_ms=self.updater.settings.command_ttl_ms,
            tolerance_ms=GROUND_CLOCK_TOLERANCE_MS,
        )
        refusal: tuple[str, str] | None = None if stale is None else (stale.reason, stale.detail)
        sealed = None if refusal is not None else self._auth.seal_command(drone_id, codec.encode(message))
        if refusal is None and sealed is None and drone_id in self.updater.drones:
            refusal = ("no_key", "the keystore holds no key of this drone (any more)")
        if refusal is not None:
            reason, detail = refusal
            self._drop("command", reason, f"{message.get('cmdId')}: {detail}", drone_id)
            self._fail_command(message, reason, detail)
            events = self.updater.refuse_command(message, source, reason, detail)
            self._after((), events, origin)
            return
        try:
            events = self.updater.record_command(message, source)
        except FleetDomainError as exc:
            self._drop("command", exc.code, exc.detail, drone_id)
            self._fail_command(message, exc.detail)
            return
        assert sealed is not None  # a drone the updater knows has a key, checked above
        self._publish_command(sealed)
        self._counters.incr("sent.command")
        self._after((drone_id,), events, origin)

    def _fail_command(self, message: Any, reason: str, detail: str | None = None) -> None:
        """Tell a waiter on the command that the bridge did not send it."""
        name = _command_name(message)
        if name is None:
            return  # nobody can be waiting for a command without a drone and a cmdId
        drone_id, cmd_id = name
        status = {
            "droneId": drone_id,
            "timestamp": codec.now_ms(),
            "command": message.get("cmd"),
            "cmdId": cmd_id,
            "state": "failure",
            "reason": reason,
            "terminal": True,
            "notSent": True,
        }
        if detail is not None:
            status["detail"] = detail
        self._command_status(drone_id, cmd_id, dumps(status), terminal=True)

    def _command_status(self, drone_id: str, cmd_id: str, status: str, *, terminal: bool) -> None:
        """A status about a command: on its channel, and on its reply list when its sender waits."""
        self._redis.put_publish(keys.cmd_channel(drone_id, cmd_id), status)
        if (drone_id, cmd_id) in self._waited:
            self._redis.put_reply(keys.cmd_reply(drone_id, cmd_id), status)
            if terminal:
                del self._waited[drone_id, cmd_id]

    def _on_request(self, payload: Any) -> None:
        """Requests of the fleet client that change the fleet: a mission's assign or release, an
        admin's forget. Answered on the request's reply list with ``{"ok": true}`` or
        ``{"ok": false, "error": {...}}``."""
        if not isinstance(payload, dict) or not isinstance(payload.get("reply"), str):
            self._drop("request", "invalid", repr(payload)[:300])
            return
        op, drone_id, mission_id = payload.get("op"), payload.get("droneId"), payload.get("missionId")
        try:
            if not isinstance(drone_id, str):
                raise ValueError("no droneId")
            if op == "forget":
                source = source_from_dict(payload.get("source"))
            elif op not in ("assign", "release") or not isinstance(mission_id, str):
                raise ValueError("not an assign, release or forget request")
        except ValueError as exc:
            self._drop("request", "invalid", f"{exc}: {payload!r}"[:300])
            self._redis.put_reply(
                payload["reply"],
                dumps({"ok": False, "error": {"code": "invalid_request", "detail": repr(payload)}}),
            )
            return
        try:
            if op == "forget":
                events = self.updater.forget(drone_id, source)
            elif op == "assign":
                events = self.updater.assign_mission(drone_id, cast(str, mission_id))  # checked above
            else:
                events = self.updater.release_mission(drone_id, cast(str, mission_id))
        except CommandNotAdmitted as exc:
            self._redis.put_reply(payload["reply"], dumps({"ok": False, "error": exc.to_dict()}))
            return
        if op == "forget":
            self._forget(drone_id, events, source)
        else:
            self._after((drone_id,), events, ("mission", cast(str, mission_id), mission_id))
        self._redis.put_reply(payload["reply"], dumps({"ok": True}))

    def _forget(self, drone_id: str, events: list[Event], source: CommandSource) -> None:
        """The drone's state leaves Redis before its events go out: a client woken by
        ``DroneForgotten`` that reads the fleet no longer finds it."""
        self._written.pop(drone_id, None)
        self._last_history.pop(drone_id, None)
        self._redis.put_forget(drone_id)
        self._after((), events, (str(source.kind), source.name, None))

    # -- dispatch --------------------------------------------------------------------------------

    def _after(
        self,
        drone_ids: Iterable[str],
        events: list[Event],
        origin: Origin,
        status: dict[str, Any] | None = None,
    ) -> None:
        """Records whose revision moved, then the events: a waiter woken by an event that reads
        the record sees the change."""
        drones = self.updater.drones
        for drone_id in drone_ids:
            drone = drones.get(drone_id)
            if drone is not None and self._written.get(drone_id) != drone.revision:
                self._written[drone_id] = drone.revision
                self._redis.put_record(drone_id, dumps(drone.to_record()))
        for event in events:
            self._dispatch(event, origin, status)

    def _dispatch(self, event: Event, origin: Origin, status: dict[str, Any] | None) -> None:
        self._redis.put_publish(keys.EVENTS, dumps(event_to_dict(event)))
        if isinstance(event, LogLine):
            # A line with a sender (a command, a forget) is what that sender reads back next.
            self._db.put_log(self._log_row(event, origin), at_once=event.source is not None)
        elif isinstance(event, CommandUpdate):
            if event.cmd_id is not None:
                body: dict[str, Any] = dict(status) if status is not None else {"droneId": event.drone_id}
                body["terminal"] = event.terminal
                self._command_status(event.drone_id, event.cmd_id, dumps(body), terminal=event.terminal)
        elif isinstance(event, MissionEndRequested | SensorLost):
            self._request_mission_end(event)
        elif isinstance(event, CriticalBatteryReturn):
            message = {
                "droneId": event.drone_id,
                "timestamp": codec.now_ms(),
                "cmdId": f"ground-{uuid.uuid4().hex[:12]}",
                "mode": "action",
                "cmd": "return",
            }
            self._send(message, GROUND_SOURCE)

    def _request_mission_end(self, event: MissionEndRequested | SensorLost) -> None:
        """Onto the mission's end stream, where the mission reads it whenever it looks (a pub/sub
        message would be lost to a mission not subscribed at that moment); then the hook."""
        request = mission_end.from_event(event)
        if request is None:
            return
        key = keys.mission_end(request.mission_id)
        self._redis.put_append(key, request.to_fields(), keys.MISSION_END_MAXLEN, keys.MISSION_END_TTL_S)
        self._counters.incr("mission_end.requested")
        if self._hooks is not None and isinstance(event, MissionEndRequested):
            self._hooks.submit(event)

    def _log_row(self, event: LogLine, origin: Origin) -> dict[str, Any]:
        drone = self.updater.drones.get(event.drone_id)
        if event.source is not None:
            kind, name, mission = str(event.source.kind), event.source.name, event.source.mission_id
        else:
            kind, name, mission = origin
        if mission is None and drone is not None:
            mission = drone.mission_id
        return {
            "timestamp": ms_to_datetime(event.at_ms),
            "drone_id": event.drone_id,
            "level": event.level.name,
            "text": event.text,
            "source_kind": kind,
            "source_name": name,
            "mission_id": mission,
        }
