"""Fixtures of the bridge tests: a Redis database of their own, a migrated SQLite file the bridge
subprocess writes, one bridge per module and a drone-like ROS 2 node on the module's topics."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
import redis

from fleet.tests.support import BridgeProcess, DroneNode, migrate, unique_topics
from tests.support.redis_db import flushed_database

#: Redis database index of these tests, away from db 0 that other test modules and the API use.
REDIS_DB = 7


@pytest.fixture(scope="session")
def migrated_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One migrated SQLite file; each bridge gets a copy (migrate costs seconds)."""
    path = tmp_path_factory.mktemp("bridge-db") / "template.sqlite3"
    migrate(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="module")
def bridge_redis_url(redis_url: str) -> Iterator[str]:
    yield from flushed_database(redis_url, REDIS_DB)


@pytest.fixture(scope="module")
def rdb(bridge_redis_url: str) -> Iterator[redis.Redis]:
    client = redis.Redis.from_url(bridge_redis_url, decode_responses=True)
    yield client
    client.close()


@pytest.fixture(scope="module")
def topics() -> dict[str, str]:
    return unique_topics()


@pytest.fixture(scope="module")
def bridge_db(migrated_db: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bridge") / "db.sqlite3"
    shutil.copy(migrated_db, path)
    return path


#: Short timeouts so the monitor tests take seconds.
BRIDGE_ENV = {
    "FLEETDECK_DRONE_TIMEOUT_MS": "1500",
    "FLEETDECK_MONITOR_PERIOD_MS": "100",
    "FLEETDECK_HEARTBEAT_PERIOD_MS": "200",
    "FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS": "1000",
    "FLEETDECK_TELEMETRY_HISTORY_INTERVAL_MS": "0",
}


@pytest.fixture(scope="module")
def bridge(bridge_redis_url: str, bridge_db: Path, topics: dict[str, str]) -> Iterator[BridgeProcess]:
    proc = BridgeProcess(bridge_redis_url, f"sqlite:///{bridge_db}", topics, **BRIDGE_ENV)
    yield proc
    proc.stop()


@pytest.fixture(scope="module")
def drone_node(topics: dict[str, str], bridge: BridgeProcess) -> Iterator[DroneNode]:
    node = DroneNode(topics)
    node.wait_matched()
    yield node
    node.close()
