"""The clock of the bridge: monitor ticks, the ground heartbeat, the alive key, counter flushes.

One thread keeps the three periods; the tick itself runs on the ingest thread (the updater's only
thread), the heartbeat is published from here so a busy ingest queue does not delay it.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable

from fleet.bridge.counters import Counters
from fleet.bridge.ingest import Ingest
from fleet.bridge.redis_writer import RedisWriter

log = logging.getLogger("fleet.bridge.monitor")

ALIVE_PERIOD_S = 1.0


class Monitor:
    def __init__(
        self,
        ingest: Ingest,
        redis_writer: RedisWriter,
        counters: Counters,
        publish_heartbeat: Callable[[], None],
        *,
        monitor_period_ms: int,
        heartbeat_period_ms: int,
        alive_ttl_s: int,
    ):
        self._ingest = ingest
        self._redis = redis_writer
        self._counters = counters
        self._heartbeat = publish_heartbeat
        self._tick_s = monitor_period_ms / 1000
        self._heartbeat_s = heartbeat_period_ms / 1000
        self._alive_ttl_s = alive_ttl_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="monitor", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def halt(self) -> None:
        """Stop publishing from now on, without waiting (any thread may call it)."""
        self._stop.set()

    def stop(self, timeout_s: float = 5.0) -> None:
        self.halt()
        self._thread.join(timeout_s)

    def flush_counters(self) -> None:
        self._redis.put_counters(self._counters.take())

    def _alive(self) -> None:
        body = {"pid": os.getpid(), "at": int(time.time() * 1000), "backlog": self._ingest.backlog()}
        self._redis.put_alive(json.dumps(body), self._alive_ttl_s)

    def _run(self) -> None:
        now = time.monotonic()
        next_tick, next_heartbeat, next_alive = now + self._tick_s, now, now
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat:
                next_heartbeat += self._heartbeat_s
                try:
                    self._heartbeat()
                except Exception as exc:  # rclpy raises its own types once the context shuts down
                    log.warning("could not publish the heartbeat: %s", exc)
            if now >= next_tick:
                next_tick += self._tick_s
                self._ingest.submit_tick()
            if now >= next_alive:
                next_alive += ALIVE_PERIOD_S
                self._alive()
                self.flush_counters()
            # After a stall (suspended laptop) do not fire a burst of catch-up ticks.
            next_tick, next_heartbeat, next_alive = (
                max(t, now) for t in (next_tick, next_heartbeat, next_alive)
            )
            self._stop.wait(max(0.0, min(next_tick, next_heartbeat, next_alive) - time.monotonic()))
