"""Fixtures of the mission application's tests: the API's personas (fleet/tests/api_fixtures.py),
and a Celery broker of their own (a Redis database no worker reads), so that a test sees exactly
what a request queued."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import redis

from missions.keys import MISSIONS_QUEUE
from webapp.celery import app as celery_app

pytest_plugins = ["fleet.tests.api_fixtures"]

#: The broker's Redis database in these tests.
BROKER_DB = 14


@pytest.fixture
def broker_url(redis_url: str) -> Iterator[str]:
    """The Celery app's broker for one test; the app's own again afterwards, for the tests after."""
    url = redis_url.rsplit("/", 1)[0] + f"/{BROKER_DB}"
    previous = celery_app.conf.broker_url
    celery_app.conf.update(broker_url=url)
    yield url
    celery_app.conf.update(broker_url=previous)


@pytest.fixture
def broker(broker_url: str) -> Iterator[redis.Redis]:
    """The test broker, emptied; ``queued(broker)`` lists the mission ids waiting in it."""
    client = redis.Redis.from_url(broker_url, decode_responses=True)
    client.flushdb()
    yield client
    client.flushdb()
    client.close()


def queued(client: redis.Redis) -> list[str]:
    """The mission ids of the ``missions.run`` messages waiting in the broker, oldest first."""
    import base64
    import json

    ids = []
    for raw in reversed(client.lrange(MISSIONS_QUEUE, 0, -1)):
        message = json.loads(raw)
        args, _kwargs, _embed = json.loads(base64.b64decode(message["body"]))
        ids.append(args[0])
    return ids
