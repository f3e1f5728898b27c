"""The running bridge keeps the telemetry history within FLEETDECK_TELEMETRY_RETENTION_DAYS: what
was older when it started, and what ages while it runs."""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
import redis

from fleet.bridge import keys
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, db_rows, wait_for

COUNT = "SELECT COUNT(*) FROM fleet_telemetrysample WHERE drone_id = ?"
INSERT = "INSERT INTO fleet_telemetrysample (drone_id, timestamp, mission_id, data) VALUES (?, ?, NULL, '{}')"


def _insert(db: Path, drone_id: str, age: timedelta, n: int) -> None:
    """History rows as Django stores them on SQLite (UTC, naive ISO text)."""
    stamp = (datetime.now(UTC) - age).replace(tzinfo=None).isoformat(sep=" ")
    with sqlite3.connect(db, timeout=10) as conn:
        conn.executemany(INSERT, [(drone_id, stamp)] * n)


def _count(db: Path, drone_id: str) -> int:
    return db_rows(db, COUNT, drone_id)[0][0]


@pytest.fixture(scope="module")
def bridge(bridge_redis_url: str, bridge_db: Path, topics: dict[str, str]) -> Iterator[BridgeProcess]:
    _insert(bridge_db, "old01", timedelta(days=3), 12_000)  # more than one purge chunk
    _insert(bridge_db, "new01", timedelta(hours=1), 5)
    proc = BridgeProcess(
        bridge_redis_url,
        f"sqlite:///{bridge_db}",
        topics,
        **BRIDGE_ENV,
        FLEETDECK_TELEMETRY_RETENTION_DAYS="2",
        FLEETDECK_TELEMETRY_PURGE_PERIOD_S="1",
        LOG_LEVEL="INFO",
    )
    yield proc
    proc.stop()


def test_history_older_than_the_retention_goes_and_the_rest_stays(
    bridge: BridgeProcess, bridge_db: Path, rdb: redis.Redis
) -> None:
    wait_for(lambda: _count(bridge_db, "old01") == 0, 30, "the expired history deleted at start")
    assert _count(bridge_db, "new01") == 5
    wait_for(
        lambda: int(rdb.hget(keys.COUNTERS, "purged.telemetry_history") or 0) == 12_000,
        10,
        "the deletions counted (counters reach Redis once a second)",
    )
    wait_for(
        lambda: "deleted 12000 telemetry samples older than 2 days" in bridge.output(),
        10,
        "one log line for the whole pass",
    )
    _insert(bridge_db, "aged01", timedelta(days=2, minutes=1), 3)  # ages while the bridge runs
    wait_for(lambda: _count(bridge_db, "aged01") == 0, 15, "the next pass, a period later")
    assert _count(bridge_db, "new01") == 5
    assert bridge.proc.poll() is None
