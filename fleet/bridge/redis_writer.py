"""The thread that writes to Redis: everything queued since the last round trip goes in one
pipeline, so 5,000 telemetry messages a second cost tens of round trips, not thousands.

Batching adapts to the load: an idle bridge writes each operation as it comes (lowest latency);
under load the queue fills while a pipeline executes and the next batch is larger. Within a batch
only the newest telemetry of each drone is SET (every message is still PUBLISHed), and the SETs
go first so that a subscriber reading the key after a message sees at least that message.

A batch's telemetry is one ``EVAL`` of :data:`WRITE_TELEMETRY` rather than a SET and a PUBLISH
per message: redis-py spends ~8 us less CPU per message when it packs one command and parses one
reply instead of two of each (25 -> 16 us a message in pipelines of 15 messages, this machine), and
the bridge's CPU is what limits it at 1,000 drones. ``EVAL`` rather than ``EVALSHA``: a Redis that
restarted has no script to lose, and hashing 300 bytes per pipeline costs Redis nothing measurable.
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

#: KEYS: the telemetry keys of the drones in the batch. ARGV: for each key its value, then the batch
#: channel and payload, then (channel, message) pairs to PUBLISH in order. Returns the key count.
WRITE_TELEMETRY = """
local n = #KEYS
for i = 1, n do
  redis.call('SET', KEYS[i], ARGV[i])
end
for i = n + 3, #ARGV, 2 do
  redis.call('PUBLISH', ARGV[i], ARGV[i + 1])
end
redis.call('PUBLISH', ARGV[n + 1], ARGV[n + 2])
return n
"""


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
        telemetry = [op for op in batch if op[0] == "telem"]
        latest = {op[1]: op for op in telemetry}
        #: Position of the telemetry EVAL in the pipeline and the messages it carries.
        weights: dict[int, int] = {}
        if telemetry:
            weights[self._telemetry(pipe, telemetry, latest)] = len(telemetry)
        for op in batch:
            kind = op[0]
            if kind == "record":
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
        results = self._execute(pipe, len(batch))
        if results is None:
            return
        self._known.update(latest)
        self._known.update(op[1] for op in batch if op[0] == "record")
        failed = [(index, r) for index, r in enumerate(results) if isinstance(r, Exception)]
        if failed:
            lost = sum(weights.get(index, 1) for index, _ in failed)
            self._counters.incr("dropped.redis_error", lost)
            self._errors.log(logging.ERROR, "error", f"{lost} Redis writes failed: {failed[0][1]}")
        if telemetry and not any(index in weights for index, _ in failed):
            self._counters.incr("written.telemetry", len(telemetry))

    def _telemetry(
        self,
        pipe: redis.client.Pipeline,
        telemetry: list[tuple[Any, ...]],
        latest: dict[str, tuple[Any, ...]],
    ) -> int:
        """The batch's telemetry: new drones added to the fleet set, then one :data:`WRITE_TELEMETRY`
        (its index in the pipeline is returned)."""
        new = [drone_id for drone_id in latest if drone_id not in self._known]
        if new:
            pipe.sadd(keys.DRONES, *new)
        names = [keys.telem(drone_id) for drone_id in latest]
        args: list[str] = []
        for _, _, raw, received_ms in latest.values():
            body = raw.rstrip()
            args.append(f'{body[:-1]},"receivedMs":{received_ms}}}')
        args.append(keys.TELEMETRY_BATCH)
        args.append(telemetry_batch.encode((op[1], op[2]) for op in telemetry))
        for _, drone_id, raw, _ in telemetry:
            args.append(keys.telem_channel(drone_id))
            args.append(raw)
        pipe.eval(WRITE_TELEMETRY, len(names), *names, *args)
        return len(pipe.command_stack) - 1

    def _execute(self, pipe: redis.client.Pipeline, size: int) -> list[Any] | None:
        """Run the pipeline, retrying while Redis is unreachable (the bridge keeps ingesting
        meanwhile); after the bridge is told to stop, give up after a few tries and count the loss
        (None). The results hold an exception for each command Redis refused."""
        attempts = 0
        while True:
            try:
                results = pipe.execute(raise_on_error=False)
            except (redis.ConnectionError, redis.TimeoutError) as exc:
                attempts += 1
                self._errors.log(logging.ERROR, "down", f"Redis unreachable, retrying: {exc}")
                if attempts >= (10 if self._stopping else 120):
                    self._counters.incr("dropped.redis_unavailable", size)
                    return None
                time.sleep(0.5)
                continue
            return results
