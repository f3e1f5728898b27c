"""The thread that writes the telemetry history and the event log to the database in batches.

Rows are queued by the ingest thread and bulk-inserted every ``flush_ms`` (or sooner when many are
waiting), so neither the ROS 2 callbacks nor the status updater ever wait for the database. A
failed insert is logged and its rows counted as dropped: the bridge keeps running on a locked or
unreachable database.

The same thread keeps the history within its retention (fleet/retention.py): every
``purge_period_s`` it deletes expired samples, one chunk after each batch of inserts until none is
left, so a purge of months of history never holds the inserts back for long.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from datetime import UTC, datetime
from typing import Any

from django.db import DatabaseError, close_old_connections, connection

from fleet import retention
from fleet.bridge.counters import Counters, RateLimitedLog
from fleet.models import EventLog, TelemetrySample

log = logging.getLogger("fleet.bridge.db")

#: Rows per INSERT statement (SQLite allows 32766 variables; 5 columns a row).
BULK_SIZE = 500
#: Flush early when this many rows wait, whatever the period.
EARLY_FLUSH_ROWS = 10_000
_STOP = object()


def ms_to_datetime(ms: int) -> datetime:
    return datetime.fromtimestamp(ms / 1000, UTC)


class DbWriter:
    def __init__(
        self,
        counters: Counters,
        flush_ms: int = 1000,
        retention_days: int = retention.DEFAULT_RETENTION_DAYS,
        purge_period_s: float = retention.DEFAULT_PURGE_PERIOD_S,
    ):
        self._counters = counters
        self._period_s = flush_ms / 1000
        self._retention_days = retention_days
        self._purge_period_s = purge_period_s
        self._next_purge = time.monotonic()  # a first pass at start: the bridge may have been down
        self._purged_in_pass = 0
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._errors = RateLimitedLog(log)
        self._thread = threading.Thread(target=self._run, name="db-writer", daemon=True)

    def put_sample(
        self, drone_id: str, timestamp_ms: int, mission_id: str | None, data: dict[str, Any]
    ) -> None:
        self._queue.put(("telem", drone_id, timestamp_ms, mission_id, data))

    def put_log(self, row: dict[str, Any]) -> None:
        self._queue.put(("log", row))

    def backlog(self) -> int:
        return self._queue.qsize()

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 30.0) -> None:
        """Insert what is queued, then stop."""
        self._queue.put(_STOP)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        try:
            stop = False
            while not stop:
                deadline = time.monotonic() + self._period_s
                samples: list[TelemetrySample] = []
                logs: list[EventLog] = []
                while len(samples) + len(logs) < EARLY_FLUSH_ROWS:
                    timeout = deadline - time.monotonic()
                    if timeout <= 0:
                        break
                    try:
                        item = self._queue.get(timeout=timeout)
                    except queue.Empty:
                        break
                    if item is _STOP:
                        stop = True
                        break
                    self._add(item, samples, logs)
                if stop:  # drain what was queued before the stop
                    while True:
                        try:
                            item = self._queue.get_nowait()
                        except queue.Empty:
                            break
                        if item is not _STOP:
                            self._add(item, samples, logs)
                self._insert(EventLog, logs, "event_log")
                self._insert(TelemetrySample, samples, "telemetry_history")
                if not stop and time.monotonic() >= self._next_purge:
                    self._purge_chunk()
        finally:
            connection.close()

    @staticmethod
    def _add(item: tuple[Any, ...], samples: list[TelemetrySample], logs: list[EventLog]) -> None:
        if item[0] == "telem":
            _, drone_id, ts, mission_id, data = item
            samples.append(
                TelemetrySample(
                    drone_id=drone_id, timestamp=ms_to_datetime(ts), mission_id=mission_id, data=data
                )
            )
        else:
            logs.append(EventLog(**item[1]))

    def _purge_chunk(self) -> None:
        """One chunk of expired history; the next pass waits a period once nothing is left."""
        close_old_connections()
        try:
            deleted = retention.purge_chunk(self._retention_days)
        except DatabaseError as exc:
            self._counters.incr("errors.telemetry_purge")
            self._errors.log(logging.ERROR, "purge", f"could not delete expired telemetry history: {exc}")
            connection.close()
            self._next_purge = time.monotonic() + self._purge_period_s
            return
        if deleted:
            self._counters.incr("purged.telemetry_history", deleted)
            self._purged_in_pass += deleted
        if deleted < retention.PURGE_CHUNK:
            if self._purged_in_pass:
                log.info(
                    "deleted %d telemetry samples older than %d days",
                    self._purged_in_pass,
                    self._retention_days,
                )
            self._purged_in_pass = 0
            self._next_purge = time.monotonic() + self._purge_period_s

    def _insert(self, model: type[Any], rows: list[Any], name: str) -> None:
        if not rows:
            return
        close_old_connections()
        try:
            model.objects.bulk_create(rows, batch_size=BULK_SIZE)
        except DatabaseError as exc:
            self._counters.incr(f"dropped.{name}", len(rows))
            self._errors.log(logging.ERROR, name, f"could not write {len(rows)} {name} rows: {exc}")
            connection.close()
            return
        self._counters.incr(f"written.{name}", len(rows))
