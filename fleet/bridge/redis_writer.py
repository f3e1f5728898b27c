"""The thread that writes to Redis: everything queued since the last round trip goes in one
pipeline, so 5,000 telemetry messages a second cost tens of round trips, not thousands.

Batching adapts to the load: an idle bridge writes each operation as it comes (lowest latency);
under load the queue fills while a pipeline executes and the next batch is larger. Within a batch
only the newest telemetry of each drone is SET (every message is still PUBLISHed), and the SETs
go first so that a subscriber reading the key after a message sees at least that message.

A batch's SETs and PUBLISHes (telemetry, records, events, command statuses) are one ``EVAL`` of
:data:`WRITE_BATCH` rather than a command each: redis-py spends ~8 us less CPU per message when it
packs one command and parses one reply instead of two of each (25 -> 16 us a message in pipelines
of 15 telemetry messages, this machine), and the bridge's CPU is what limits it at 1,000 drones;
a fleet registering at once (a record and three events per drone) gains the most. ``EVAL`` rather
than ``EVALSHA``: a Redis that restarted has no script to lose, and hashing 200 bytes per pipeline
costs Redis nothing measurable. Within the script every SET goes before every PUBLISH, so a
subscriber woken by a message that reads a key sees at least what that message announced.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import redis

from fleet.bridge import batch as telemetry_batch
from fleet.bridge import keys
from fleet.bridge.counters import Counters, RateLimitedLog

log = logging.getLogger("fleet.bridge.redis")

MAX_BATCH = 2000
_STOP = ("stop",)

#: KEYS: the keys to SET, ARGV: their values, then (channel, message) pairs to PUBLISH in order.
WRITE_BATCH = """
local n = #KEYS
for i = 1, n do
  redis.call('SET', KEYS[i], ARGV[i])
end
for i = n + 1, #ARGV, 2 do
  redis.call('PUBLISH', ARGV[i], ARGV[i + 1])
end
return n
"""


def _stamped(raw: str, received_ms: int) -> str:
    """A telemetry message as stored: the drone's JSON object with the ground's ``receivedMs``."""
    return f'{raw.rstrip()[:-1]},"receivedMs":{received_ms}}}'


def _queue_others(pipe: redis.client.Pipeline, others: list[tuple[Any, ...]]) -> int | None:
    """Counters, the alive key, replies and stream entries into ``pipe``; returns the index of
    the command that sets ``keys.EPOCH`` only when it is missing (which it never is unless Redis
    lost everything)."""
    epoch_at = None
    for op in others:
        if op[0] == "hincr":
            for name, amount in op[1].items():
                pipe.hincrby(keys.COUNTERS, name, amount)
        elif op[0] == "alive":
            pipe.set(keys.ALIVE, op[1], ex=op[2])
            epoch_at = len(pipe.command_stack)
            pipe.set(keys.EPOCH, "1", nx=True)
        elif op[0] == "reply":
            pipe.rpush(op[1], op[2])  # in order, for a BLPOP
            pipe.expire(op[1], 60)
        elif op[0] == "append":
            pipe.xadd(op[1], op[2], maxlen=op[3], approximate=False)
            pipe.expire(op[1], op[4])
    return epoch_at


def _segments(batch: list[tuple[Any, ...]]) -> list[list[tuple[Any, ...]]]:
    """The batch cut around each ``forget``: a pipeline reorders its operations (SETs first), so
    a drone forgotten and then registered again within one batch needs three writes, in order."""
    segments: list[list[tuple[Any, ...]]] = [[]]
    for op in batch:
        if op[0] == "forget":
            segments += [[op], []]
        else:
            segments[-1].append(op)
    return [segment for segment in segments if segment]


class RedisWriter:
    """Owns one Redis connection; other threads call the ``put_*`` methods (never blocking)."""

    def __init__(
        self, client: redis.Redis, counters: Counters, on_state_lost: Callable[[], None] = lambda: None
    ):
        """``on_state_lost`` is called (on this thread) when Redis turns out to have lost what the
        bridge wrote: whoever holds the state must write it again (``put_state``)."""
        self._redis = client
        self._counters = counters
        self._on_state_lost = on_state_lost
        self._queue: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self._known: set[str] = set()
        # Every counter increment Redis has applied: written again as totals if Redis loses them.
        self._counted: Counter[str] = Counter()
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

    def put_forget(self, drone_id: str) -> None:
        """Remove the drone's state (fleet set, record, latest telemetry) after everything queued
        before, and before anything queued after: its next message registers it anew."""
        self._queue.put(("forget", drone_id))

    def put_state(self, drone_id: str, record_json: str, telemetry: tuple[str, int] | None) -> None:
        """Write a drone's record and latest telemetry (raw JSON, received ms) again, without
        publishing anything: the live state Redis lost."""
        self._queue.put(("state", drone_id, record_json, telemetry))

    def put_reply(self, key: str, payload: str) -> None:
        self._queue.put(("reply", key, payload))

    def put_append(self, key: str, fields: dict[str, str], maxlen: int, ttl_s: int) -> None:
        """Append an entry to a stream, kept to its last ``maxlen`` entries, expiring ``ttl_s``
        after this write: a record for readers that were not listening when it was written."""
        self._queue.put(("append", key, fields, maxlen, ttl_s))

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
            for segment in _segments([op for op in batch if op is not _STOP]):
                if segment[0][0] == "forget":
                    self._forget(segment[0][1])
                else:
                    self._write(segment)
            if stop:
                return

    def _write(self, batch: list[tuple[Any, ...]]) -> None:
        if not batch:
            return
        sets: dict[str, str] = {}
        publish: list[str] = []
        latest: dict[str, tuple[Any, ...]] = {}
        telemetry: list[tuple[str, str]] = []
        records: set[str] = set()
        others: list[tuple[Any, ...]] = []
        for op in batch:
            kind = op[0]
            if kind == "telem":
                latest[op[1]] = op
                telemetry.append((op[1], op[2]))
                publish += (keys.telem_channel(op[1]), op[2])
            elif kind == "record":
                records.add(op[1])
                sets[keys.record(op[1])] = op[2]
            elif kind == "pub":
                publish += (op[1], op[2])
            elif kind == "state":
                records.add(op[1])
                sets[keys.record(op[1])] = op[2]
                if op[3] is not None and op[1] not in latest:
                    sets[keys.telem(op[1])] = _stamped(*op[3])
            else:
                others.append(op)
        for drone_id, (_, _, raw, received_ms) in latest.items():
            sets[keys.telem(drone_id)] = _stamped(raw, received_ms)
        if telemetry:
            publish += (keys.TELEMETRY_BATCH, telemetry_batch.encode(telemetry))
        pipe = self._redis.pipeline(transaction=False)
        new = [d for d in (*latest, *records) if d not in self._known]
        if new:
            pipe.sadd(keys.DRONES, *new)
        script_at = None
        if sets or publish:
            script_at = len(pipe.command_stack)
            pipe.eval(WRITE_BATCH, len(sets), *sets, *sets.values(), *publish)
        # After the script: a mission request's reply must not wake its caller before the record
        # and the events it answers for are written.
        epoch_at = _queue_others(pipe, others)
        results = self._execute(pipe, len(batch))
        if results is None:
            return
        self._applied(others, state_lost=epoch_at is not None and results[epoch_at] is True)
        refused = [index for index, r in enumerate(results) if isinstance(r, Exception)]
        script_refused = script_at in refused
        if refused:
            # The script carries every telemetry, record and publish operation of the batch.
            lost = len(refused) - 1 + len(batch) - len(others) if script_refused else len(refused)
            self._counters.incr("dropped.redis_error", lost)
            self._errors.log(logging.ERROR, "error", f"{lost} Redis writes failed: {results[refused[0]]}")
            if script_refused:
                return
        self._known.update(new)
        if telemetry:
            self._counters.incr("written.telemetry", len(telemetry))

    def _applied(self, others: list[tuple[Any, ...]], state_lost: bool) -> None:
        """Note the counter increments of a batch Redis ran; ``state_lost``: it found the epoch
        missing (:meth:`_state_lost`)."""
        for increments in (op[1] for op in others if op[0] == "hincr"):
            self._counted.update(increments)
        if state_lost:
            self._state_lost()

    def _state_lost(self) -> None:
        """Redis restarted empty (or was flushed): every id goes into the fleet set again with its
        next write, and the state's owner writes it all (``on_state_lost``)."""
        self._known.clear()
        self._counters.incr("redis.state_rebuilt")
        log.warning("Redis has lost the live state (restarted empty?): writing it all again")
        self._restore_counters()
        self._on_state_lost()

    def _restore_counters(self) -> None:
        """Write this process's counter totals over what the empty Redis has collected since it
        came back (only increments this writer applied, all of them: nothing counted twice).
        Counts made by earlier bridge processes are gone with the old Redis."""
        if not self._counted:
            return
        pipe = self._redis.pipeline(transaction=False)
        pipe.hset(keys.COUNTERS, items=[field for pair in self._counted.items() for field in pair])
        results = self._execute(pipe, 1)
        if results is None or isinstance(results[0], Exception):
            self._errors.log(logging.ERROR, "counters", f"could not write the counters again: {results}")

    def _forget(self, drone_id: str) -> None:
        pipe = self._redis.pipeline(transaction=True)  # all or nothing: no half-forgotten drone
        pipe.srem(keys.DRONES, drone_id)
        pipe.delete(keys.record(drone_id), keys.telem(drone_id))
        results = self._execute(pipe, 1)
        if results is None or any(isinstance(r, Exception) for r in results):
            self._counters.incr("dropped.redis_error")
            self._errors.log(logging.ERROR, "forget", f"could not remove {drone_id} from Redis: {results}")
            return
        self._known.discard(drone_id)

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
