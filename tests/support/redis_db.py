"""A Redis database of a test module's own on the run's server (``redis_url``)."""

from __future__ import annotations

from collections.abc import Iterator

import redis


def flushed_database(redis_url: str, index: int) -> Iterator[str]:
    """The URL of database ``index`` on ``redis_url``'s server, emptied before and after: the body
    of a fixture (``yield from``)."""
    url = redis_url.rsplit("/", 1)[0] + f"/{index}"
    client = redis.Redis.from_url(url)
    try:
        client.flushdb()
        yield url
        client.flushdb()
    finally:
        client.close()
