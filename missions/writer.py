"""The one thread of a worker process that writes its missions' records to the database.

A mission logs and steps through its trace many times a second, and a worker runs many missions:
a row per call, each on a database connection of the calling thread, would cost a connection per
mission thread and a transaction per line. Instead every record of every mission of the process is
queued here and written every :data:`FLUSH_S` in one transaction (bulk inserts of the log lines and
trace steps, the missions' updates in order), and the live events of what was written are published
after the commit (:mod:`missions.live`). :meth:`RecordWriter.flush` waits until everything queued
before it is written: a mission's task calls it before it returns.

A batch the database refuses is tried again :data:`ATTEMPTS` times, then dropped: logged with its
size and counted in :attr:`RecordWriter.dropped`, never silently.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from typing import Any

import redis
from django.db import DatabaseError, connection, transaction

from missions import live
from missions.models import Mission, MissionDrone, MissionEvent, MissionLogLine, MissionTraceStep

log = logging.getLogger("missions.writer")

FLUSH_S = 0.1
ATTEMPTS = 3
RETRY_S = 0.5


@dataclass(frozen=True)
class Update:
    """A change of a mission's row, with the event that records it. ``when_status``: applied only
    while the mission has this status (a late end never overwrites one the reaper recorded)."""

    mission_id: str
    fields: dict[str, Any]
    event: tuple[str, dict[str, Any]] | None = None
    when_status: str | None = None
    #: Drones to list among those the mission has held (the history's drone filter).
    drones: tuple[str, ...] = ()


@dataclass
class _Batch:
    logs: list[MissionLogLine] = field(default_factory=list)
    traces: list[MissionTraceStep] = field(default_factory=list)
    #: In the order queued: the live events of the log lines and trace steps, and the updates
    #: (whose events are known once applied).
    items: list[dict[str, Any] | Update] = field(default_factory=list)


class RecordWriter:
    def __init__(self, client: redis.Redis, flush_s: float = FLUSH_S):
        self._redis = client
        self._flush_s = flush_s
        self._cond = threading.Condition()
        self._batch = _Batch()
        self._queued = 0
        self._written = 0
        self._hurry = False
        self._stopping = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._loop, name="mission-records", daemon=True)
        self._thread.start()

    # -- queueing (any thread) -----------------------------------------------------------------
    def log(self, mission_id: str, at_ms: int, subroutine: str, text: str) -> None:
        row = MissionLogLine(mission_id=mission_id, at_ms=at_ms, subroutine=subroutine, text=text)
        payload = live.event(mission_id, "log", atMs=at_ms, subroutine=subroutine, text=text)
        self._queue(lambda b: (b.logs.append(row), b.items.append(payload)))

    def trace(self, mission_id: str, at_ms: int, line: int, subroutine: str, block_id: str | None) -> None:
        row = MissionTraceStep(
            mission_id=mission_id, at_ms=at_ms, line=line, subroutine=subroutine, block_id=block_id or ""
        )
        payload = live.event(
            mission_id, "trace", atMs=at_ms, line=line, subroutine=subroutine, blockId=block_id
        )
        self._queue(lambda b: (b.traces.append(row), b.items.append(payload)))

    def update(self, update: Update) -> None:
        self._queue(lambda b: b.items.append(update))

    def _queue(self, add: Any) -> None:
        with self._cond:
            add(self._batch)
            self._queued += 1

    def flush(self, timeout_s: float = 10.0) -> bool:
        """Wait until everything queued so far is written (or dropped); whether it was in time."""
        with self._cond:
            target = self._queued
            self._hurry = True
            self._cond.notify_all()
            return self._cond.wait_for(lambda: self._written >= target, timeout_s)

    def stop(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then end the thread and close its database connection."""
        with self._cond:
            self._stopping = True
        self.flush(timeout_s)
        self._thread.join(timeout_s)

    # -- the writing thread --------------------------------------------------------------------
    def _loop(self) -> None:
        try:
            while True:
                with self._cond:
                    if not self._hurry:
                        self._cond.wait(self._flush_s)
                    self._hurry = False
                    batch, self._batch = self._batch, _Batch()
                    target, stopping = self._queued, self._stopping
                if batch.items:
                    self._write(batch)
                with self._cond:
                    self._written = target
                    self._cond.notify_all()
                if stopping:
                    return
        finally:
            connection.close()

    def _write(self, batch: _Batch) -> None:
        for attempt in range(1, ATTEMPTS + 1):
            try:  # one connection for the thread's life; a failed one is closed and made again
                with transaction.atomic():
                    events = self._apply(batch)
                break
            except DatabaseError:
                log.exception("writing %d mission records failed (attempt %d)", len(batch.items), attempt)
                connection.close()
                if attempt == ATTEMPTS:
                    self.dropped += len(batch.items)
                    log.error("dropped %d mission records (%d in all)", len(batch.items), self.dropped)
                    return
                threading.Event().wait(RETRY_S)
        live.publish(self._redis, events)

    @staticmethod
    def _apply(batch: _Batch) -> list[dict[str, Any]]:
        """Write the batch; the live events of what was written, in the order it was queued."""
        MissionLogLine.objects.bulk_create(batch.logs)
        MissionTraceStep.objects.bulk_create(batch.traces)
        published: list[dict[str, Any]] = []
        rows: list[MissionEvent] = []
        drones: list[MissionDrone] = []
        for item in batch.items:
            if not isinstance(item, Update):
                published.append(item)
                continue
            missions = Mission.objects.filter(pk=item.mission_id)
            if item.when_status is not None:
                missions = missions.filter(status=item.when_status)
            if not missions.update(**item.fields):
                continue
            drones += [MissionDrone(mission_id=item.mission_id, drone_id=d) for d in item.drones]
            if item.event is not None:
                kind, data = item.event
                rows.append(
                    MissionEvent(mission_id=item.mission_id, at_ms=data["atMs"], kind=kind, data=data)
                )
                published.append(live.event(item.mission_id, kind, **data))
        MissionEvent.objects.bulk_create(rows)
        MissionDrone.objects.bulk_create(drones, ignore_conflicts=True)
        return published


_writer: RecordWriter | None = None
_lock = threading.Lock()


def record_writer() -> RecordWriter:
    """The process's writer (started on first use)."""
    global _writer  # noqa: PLW0603 -- one per process
    from fleet.api.deps import get_fleet_client

    with _lock:
        if _writer is None:
            _writer = RecordWriter(get_fleet_client().redis)
        return _writer
