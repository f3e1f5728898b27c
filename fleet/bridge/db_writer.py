"""The thread that writes the telemetry history and the event log to the database in batches.

Rows are queued by the ingest thread and bulk-inserted every ``flush_ms`` (or sooner when many are
waiting, or at once with an event-log line a person's action caused: the audit line of a command
sent through the API), so neither the ROS 2 callbacks nor the status updater ever wait for the
database. A
failed insert is logged and its rows counted as dropped: the bridge keeps running on a locked or
unreachable database.

The history (1,000 rows a second at 1,000 drones) is inserted with one prepared statement run by
the driver's ``executemany`` in one transaction, its ``data`` column given the JSON text exactly as
the drone sent it (the intake validated that text; Redis already carries it), not through model
instances and ``bulk_create``, which re-serialise every message. Measured on SQLite: 50 against
19-29 us of CPU a row. What that saves matters more than its size: this thread shares the GIL with
the command path, and while it built and compiled a second's rows a command waited for the GIL
(bench_ground.py at 1000 drones: POST -> agent p99 38.7 ms with ``bulk_create``, 19.1 ms with no
history at all; docs/performance.md, third session).

The same thread keeps the history within its retention (fleet/retention.py): every
``purge_period_s`` it deletes expired samples, one chunk after each batch of inserts until none is
left, so a purge of months of history never holds the inserts back for long.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from functools import cache
from typing import Any

from django.db import DatabaseError, close_old_connections, connection, transaction

from accounts.columns import column_of
from fleet import retention
from fleet.bridge.counters import Counters, RateLimitedLog
from fleet.models import EventLog, TelemetrySample

log = logging.getLogger("fleet.bridge.db")

#: Event-log rows per INSERT of ``bulk_create`` (SQLite allows 32766 variables; 8 columns a row).
BULK_SIZE = 500
#: The history's columns, in the order of the rows ``put_sample`` queues.
SAMPLE_COLUMNS = ("drone_id", "timestamp", "mission_id", "data")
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

    def put_sample(self, drone_id: str, timestamp_ms: int, mission_id: str | None, raw: str) -> None:
        """``raw``: the message's JSON text, validated (it is stored as it is)."""
        self._queue.put(("telem", drone_id, timestamp_ms, mission_id, raw))

    def put_log(self, row: dict[str, Any], *, at_once: bool = False) -> None:
        """``at_once``: write the batch now, this row included, instead of at the period's end:
        the line a person's action caused (a command sent) is read back by that person right
        after (``GET /api/drones/logs`` after ``POST .../cmd``)."""
        self._queue.put(("log", row, at_once))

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
                samples: list[tuple[Any, ...]] = []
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
                    if item[0] == "log" and item[2]:
                        break
                if stop:  # drain what was queued before the stop
                    while True:
                        try:
                            item = self._queue.get_nowait()
                        except queue.Empty:
                            break
                        if item is not _STOP:
                            self._add(item, samples, logs)
                self._insert(logs, "event_log", _insert_logs)
                self._insert(samples, "telemetry_history", _insert_samples)
                if not stop and time.monotonic() >= self._next_purge:
                    self._purge_chunk()
        finally:
            connection.close()

    @staticmethod
    def _add(item: tuple[Any, ...], samples: list[tuple[Any, ...]], logs: list[EventLog]) -> None:
        if item[0] == "telem":
            _, drone_id, ts, mission_id, raw = item
            samples.append((drone_id, ms_to_datetime(ts), mission_id, raw))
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

    def _insert(self, rows: list[Any], name: str, insert: Callable[[list[Any]], None]) -> None:
        if not rows:
            return
        close_old_connections()
        try:
            insert(rows)
        except DatabaseError as exc:
            self._counters.incr(f"dropped.{name}", len(rows))
            self._errors.log(logging.ERROR, name, f"could not write {len(rows)} {name} rows: {exc}")
            connection.close()
            return
        self._counters.incr(f"written.{name}", len(rows))


def _insert_logs(rows: list[EventLog]) -> None:
    EventLog.objects.bulk_create(rows, batch_size=BULK_SIZE)


@cache
def _sample_insert_sql() -> str:
    """The history's INSERT of one row of ``SAMPLE_COLUMNS``, quoted for this database."""
    meta = TelemetrySample._meta
    quote = connection.ops.quote_name
    columns = ", ".join(quote(column_of(meta.get_field(name))) for name in SAMPLE_COLUMNS)
    values = ", ".join(["%s"] * len(SAMPLE_COLUMNS))
    return f"INSERT INTO {quote(meta.db_table)} ({columns}) VALUES ({values})"


def _insert_samples(rows: list[tuple[Any, ...]]) -> None:
    """INSERT history rows of ``SAMPLE_COLUMNS``, all or none. The timestamp goes through its
    field's own conversion for this database; ``data`` is JSON text, which is what a JSON column
    takes on SQLite and PostgreSQL alike (and what ``TelemetrySample.data`` reads back as a dict)."""
    timestamp = TelemetrySample._meta.get_field("timestamp")
    params = [(d, timestamp.get_db_prep_save(t, connection), m, raw) for d, t, m, raw in rows]
    with transaction.atomic(), connection.cursor() as cursor:
        cursor.executemany(_sample_insert_sql(), params)
