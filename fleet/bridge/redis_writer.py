"""The thread that writes to Redis: everything queued since the last round trip goes in one
pipeline, so 5,000 telemetry messages a second cost tens of round trips, not thousands.

Batching adapts to the load: an idle bridge writes each operation as it comes (lowest latency);
under load the queue fills while a pipeline executes and the next batch is larger. Within a batch
only the newest telemetry of each drone is SET (every message is still PUBLISHed), and the SETs
go first so that a subscriber reading the key after a message sees at least that message.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Any

import redis

from fleet.bridge import batch as telemetry_batch
from fleet.bridge import keys
from fleet.bridge.counters import Counters, RateLimitedLog

log = logging.getLogger("fleet.bridge.redis")

MAX_BATCH = 2000
_STOP = ("stop",)


class RedisWriter:
    """Owns one Redis connection; other threads call the ``put_*`` methods (never blocking)."""

    def __init__(self, client: redis.Redis, counters: Counters):
        self._redis = client
        self._counters = counters
        self._queue: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self._known: set[str] = set()
        self._errors = RateLimitedLog(log)
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="redis-writer", daemon=True)

    # -- producers ---------------------------------------------------------------------------

    def put_telemetry(self, drone_id: str, raw: str, received_ms: int) -> None:
        self._queue.put(("telem", drone_id, raw, received_ms))

    def put_record(self, drone_id: str, record_json: str) -> None:
        self._queue.put(("record", drone_id, record_json))

    def put_publish(self, channel: str, payload: str) -> None:
        self._queue.put(("pub", channel, payload))

    def put_counters(self, increments: dict[str, int]) -> None:
        if increments:
            self._queue.put(("hincr", increments))

    def put_alive(self, value: str, ttl_s: int) -> None:
        self._queue.put(("alive", value, ttl_s))

    def put_reply(self, key: str, payload: str) -> None:
        self._queue.put(("reply", key, payload))

    def backlog(self) -> int:
        return self._queue.qsize()

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then stop."""
        self._stopping = True
        self._queue.put(_STOP)
        self._thread.join(timeout_s)

    # -- the thread ----------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            batch = [self._queue.get()]
            while len(batch) < MAX_BATCH:
                try:
                    batch.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            stop = _STOP in batch
            self._write([op for op in batch if op is not _STOP])
            if stop:
                return

    def _write(self, batch: list[tuple[Any, ...]]) -> None:
        if not batch:
            return
        pipe = self._redis.pipeline(transaction=False)
        latest: dict[str, tuple[str, int]] = {}
        batched: list[tuple[str, str]] = []
        telemetry = 0
        for op in batch:
            if op[0] == "telem":
                latest[op[1]] = (op[2], op[3])
                telemetry += 1
        for drone_id, (raw, received_ms) in latest.items():
            if drone_id not in self._known:
                pipe.sadd(keys.DRONES, drone_id)
            body = raw.rstrip()
            pipe.set(keys.telem(drone_id), f'{body[:-1]},"receivedMs":{received_ms}}}')
        for op in batch:
            kind = op[0]
            if kind == "telem":
                pipe.publish(keys.telem_channel(op[1]), op[2])
                batched.append((op[1], op[2]))
            elif kind == "record":
                if op[1] not in self._known:
                    pipe.sadd(keys.DRONES, op[1])
                pipe.set(keys.record(op[1]), op[2])
            elif kind == "pub":
                pipe.publish(op[1], op[2])
            elif kind == "hincr":
                for name, amount in op[1].items():
                    pipe.hincrby(keys.COUNTERS, name, amount)
            elif kind == "alive":
                pipe.set(keys.ALIVE, op[1], ex=op[2])
            elif kind == "reply":
                pipe.lpush(op[1], op[2])
                pipe.expire(op[1], 60)
        if batched:
            pipe.publish(keys.TELEMETRY_BATCH, telemetry_batch.encode(batched))
        if self._execute(pipe, len(batch)):
            self._known.update(latest)
            self._known.update(op[1] for op in batch if op[0] == "record")
            if telemetry:
                self._counters.incr("written.telemetry", telemetry)

    def _execute(self, pipe: redis.client.Pipeline, size: int) -> bool:
        """Run the pipeline, retrying while Redis is unreachable (the bridge keeps ingesting
        meanwhile); after the bridge is told to stop, give up after a few tries and count the loss."""
        attempts = 0
        while True:
            try:
                results = pipe.execute(raise_on_error=False)
            except (redis.ConnectionError, redis.TimeoutError) as exc:
                attempts += 1
                self._errors.log(logging.ERROR, "down", f"Redis unreachable, retrying: {exc}")
                if attempts >= (10 if self._stopping else 120):
                    self._counters.incr("dropped.redis_unavailable", size)
                    return False
                time.sleep(0.5)
                continue
            failures = [r for r in results if isinstance(r, Exception)]
            if failures:
                self._counters.incr("dropped.redis_error", len(failures))
                self._errors.log(
                    logging.ERROR, "error", f"{len(failures)} Redis writes failed: {failures[0]}"
                )
            return True
