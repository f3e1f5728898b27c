"""The bridge's database writer against the real database of the test run (SQLite, or PostgreSQL
when ``DATABASE_URL`` names one): the history goes in as the drones' JSON text and reads back
through the model like any other row; a batch the database refuses is counted, not half-written."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

import pytest
from django.db import connection
from django.utils import timezone

from fleet.bridge.counters import Counters
from fleet.bridge.db_writer import DbWriter
from fleet.models import EventLog, TelemetrySample
from fleet.tests import messages
from tests.ros_probe import wait_until

# Transactional: the writer's thread has its own connection. Serialized rollback, as every
# transactional test here (fleet/live/tests/test_websocket.py): a flush without it re-creates
# content types that the next serialized test then loads again, and drops the role groups.
pytestmark = pytest.mark.django_db(transaction=True, serialized_rollback=True)


def _run(writer: DbWriter) -> None:
    writer.start()
    writer.stop()


def test_history_rows_read_back_as_the_messages_the_drones_sent() -> None:
    counters = Counters()
    writer = DbWriter(counters, flush_ms=50)
    sent = [messages.telemetry("dbw01", heading=float(i), timestamp=1_765_000_000_000 + i) for i in range(3)]
    texts = [json.dumps(m, separators=(",", ":")) for m in sent]
    for message, text in zip(sent, texts, strict=True):
        writer.put_sample("dbw01", message["timestamp"], "m-1", text)
    writer.put_sample("dbw02", 1_765_000_000_500, None, json.dumps(messages.telemetry("dbw02")))
    _run(writer)

    rows = list(TelemetrySample.objects.filter(drone_id="dbw01"))
    assert [r.data for r in rows] == sent  # a dict again, every field as sent
    assert [r.timestamp for r in rows] == [
        datetime(2025, 12, 6, 5, 46, 40, i * 1000, tzinfo=UTC) for i in range(3)
    ]
    assert {r.mission_id for r in rows} == {"m-1"}
    assert TelemetrySample.objects.get(drone_id="dbw02").mission_id is None
    # The model's JSON lookups see the column as JSON on every backend.
    assert TelemetrySample.objects.filter(data__heading=2.0).get().drone_id == "dbw01"
    assert counters.totals()["written.telemetry_history"] == 4


def test_a_batch_the_database_refuses_is_counted_and_the_next_one_written() -> None:
    counters = Counters()
    writer = DbWriter(counters, flush_ms=50)
    writer.start()
    try:
        writer.put_sample("bad01", 1_765_000_000_000, None, json.dumps(messages.telemetry("bad01")))
        writer.put_sample("bad01", 1_765_000_000_200, None, "{not json")  # the JSON column refuses it
        wait_until(lambda: counters.totals().get("dropped.telemetry_history") == 2, 10, "the refused batch")
        writer.put_sample("good01", 1_765_000_000_400, None, json.dumps(messages.telemetry("good01")))
        writer.put_log(_log_row("good01"))
    finally:
        writer.stop()
    assert not TelemetrySample.objects.filter(drone_id="bad01").exists(), "all of the batch, or none"
    assert TelemetrySample.objects.filter(drone_id="good01").count() == 1
    assert EventLog.objects.get(drone_id="good01").text == "Registered"
    totals = counters.totals()
    assert totals["written.telemetry_history"] == 1
    assert totals["written.event_log"] == 1


def test_a_line_a_person_caused_is_written_at_once_with_what_waited_before_it() -> None:
    counters = Counters()
    writer = DbWriter(counters, flush_ms=600_000)  # the period alone would write nothing here
    writer.start()
    try:
        writer.put_log(_log_row("now01"))
        writer.put_sample("now01", 1_765_000_000_000, None, json.dumps(messages.telemetry("now01")))
        writer.put_log({**_log_row("now01"), "text": "Sent arm (by user alice)"}, at_once=True)

        def written() -> bool:  # the counters, not the tables: SQLite locks them while it writes
            totals = counters.totals()
            return totals.get("written.event_log") == 2 and totals.get("written.telemetry_history") == 1

        wait_until(written, 15, "the batch written")
    finally:
        writer.stop()
    texts = EventLog.objects.filter(drone_id="now01").values_list("text", flat=True)
    assert sorted(texts) == ["Registered", "Sent arm (by user alice)"]


def _log_row(drone_id: str) -> dict[str, object]:
    return {
        "timestamp": datetime(2025, 12, 6, tzinfo=UTC),
        "drone_id": drone_id,
        "level": "INFO",
        "text": "Registered",
        "source_kind": "drone",
        "source_name": drone_id,
    }


def test_a_purge_the_database_refuses_is_counted_and_tried_again_next_period() -> None:
    table = connection.ops.quote_name(TelemetrySample._meta.db_table)
    away = connection.ops.quote_name("fleet_history_away")
    expired = timezone.now() - timedelta(days=3)
    TelemetrySample.objects.bulk_create(
        TelemetrySample(drone_id="old01", timestamp=expired, data={"n": n}) for n in range(5)
    )
    counters = Counters()
    writer = DbWriter(counters, flush_ms=20, retention_days=1, purge_period_s=0.3)
    with connection.cursor() as cursor:
        cursor.execute(f"ALTER TABLE {table} RENAME TO {away}")  # a real failure: no such table
    writer.start()
    try:
        try:
            wait_until(lambda: counters.totals().get("errors.telemetry_purge") == 1, 10, "the failed purge")
        finally:
            with connection.cursor() as cursor:
                cursor.execute(f"ALTER TABLE {away} RENAME TO {table}")
        wait_until(lambda: counters.totals().get("purged.telemetry_history") == 5, 10, "the next pass")
    finally:
        writer.stop()
    assert counters.totals()["errors.telemetry_purge"] == 1  # one failure a period, not a loop
    assert not TelemetrySample.objects.exists()
