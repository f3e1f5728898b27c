"""Every Redis client of the ground station reaches a Redis that asks for a password, given only
``REDIS_URL``: the channel layer, Celery (broker and results, through a real worker), the fleet
client. The bridge takes the same URL (fleet/tests run it against this run's private Redis)."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import redis

from fleet.bridge import keys
from fleet.client import FleetClient
from webapp.redis_server import RedisServer

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def password_url() -> Iterator[str]:
    """A private Redis of this module's own: it asks for its generated password."""
    with RedisServer() as server:
        assert server.port is not None
        with pytest.raises(redis.AuthenticationError):
            redis.Redis(host=server.host, port=server.port).ping()
        yield server.url


def test_the_channel_layer_sends_and_receives_through_a_redis_with_a_password(password_url: str) -> None:
    from channels_redis.core import RedisChannelLayer

    async def round_trip() -> dict:
        layer = RedisChannelLayer(hosts=[password_url], prefix="fleetdeck-test")
        channel = await layer.new_channel()
        await layer.send(channel, {"type": "hello", "n": 1})
        message = await asyncio.wait_for(layer.receive(channel), 10)
        await layer.flush()
        await layer.close_pools()
        return message

    assert asyncio.run(round_trip()) == {"type": "hello", "n": 1}


def test_the_fleet_client_reads_through_a_redis_with_a_password(password_url: str) -> None:
    redis.Redis.from_url(password_url).sadd(keys.DRONES, "drone01")
    client = FleetClient(password_url)
    assert client.redis.ping()
    assert client.redis.smembers(keys.DRONES) == {"drone01"}


def test_a_celery_worker_runs_a_task_through_a_redis_with_a_password(
    password_url: str, tmp_path: Path
) -> None:
    from celery import Celery

    env = {
        **os.environ,
        "DJANGO_SETTINGS_MODULE": "webapp.settings",
        "FLEETDECK_VAR_DIR": str(tmp_path),
        "DATABASE_URL": f"sqlite:///{tmp_path / 'db.sqlite3'}",
        "REDIS_URL": password_url,
    }
    queue = f"fleetdeck-test-{os.getpid()}"
    worker = subprocess.Popen(
        [sys.executable, "-m", "celery", "-A", "webapp", "worker", "--pool", "solo", "-Q", queue,
         "--without-heartbeat", "--without-gossip", "--without-mingle", "--loglevel", "WARNING"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    app = Celery("fleetdeck-test", broker=password_url, backend=password_url)
    try:
        # celery.accumulate is built in: it returns its arguments, through the result backend.
        result = app.send_task("celery.accumulate", args=(3, 4), queue=queue)
        assert tuple(result.get(timeout=90)) == (3, 4)
    finally:
        worker.terminate()
        output = worker.communicate(timeout=30)[0]
        app.close()
    assert "NOAUTH" not in output and "Error" not in output, output
