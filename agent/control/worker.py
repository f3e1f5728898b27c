"""The command worker: the one thread that runs the :class:`CommandCore`.

Flight-controller calls wait for an ACK (up to the driver's timeout), which must not stall the ROS
executor, so ROS callbacks only put raw messages on a queue. This thread takes them in arrival
order and ticks the status tracker in between; because the core is touched by this thread alone it
needs no lock, and statuses come out in the order things happened. Every exception raised while
handling one event is logged and counted here, the single boundary, so bad input or a driver bug
never kills the agent.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Literal

from agent.control.core import CommandCore

log = logging.getLogger("agent.control")

#: Status tracker period: 20 Hz resolves a 5 m/s drone to 25 cm, well inside any acceptance radius.
TICK_PERIOD_S = 0.05
#: Commands waiting beyond this are dropped (and counted) rather than executed very late.
MAX_PENDING = 1000

EventKind = Literal["command", "heartbeat"]


class CommandWorker:
    """Owns the thread; :meth:`submit` is safe to call from any thread."""

    def __init__(self, core: CommandCore, tick_period_s: float = TICK_PERIOD_S):
        self.core = core
        self.tick_period_s = tick_period_s
        self._queue: queue.Queue[tuple[EventKind, str | bytes] | None] = queue.Queue(MAX_PENDING)
        self._thread = threading.Thread(target=self._run, name=f"{core.drone_id}-commands", daemon=True)
        self._stopping = threading.Event()

    def start(self) -> None:
        self._thread.start()

    def submit(self, kind: EventKind, raw: str | bytes) -> None:
        try:
            self._queue.put_nowait((kind, raw))
        except queue.Full:
            self.core.counters["queue_full"] += 1
            log.error("%s - Command queue full: dropped a %s message", self.core.drone_id, kind)

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stopping.set()
        # The sentinel wakes the thread at once; if the queue is full it notices _stopping anyway.
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stopping.is_set():
            try:
                event = self._queue.get(timeout=max(0.0, next_tick - time.monotonic()))
            except queue.Empty:
                event = None
            if event is not None:
                self._guarded(self._handle, event)
            if time.monotonic() >= next_tick:
                self._guarded(self.core.tick)
                # Skip missed ticks after a long FC call instead of running them back to back.
                next_tick = max(next_tick + self.tick_period_s, time.monotonic())

    def _handle(self, event: tuple[EventKind, str | bytes]) -> None:
        kind, raw = event
        if kind == "command":
            self.core.handle_raw_command(raw)
        else:
            self.core.handle_raw_heartbeat(raw)

    def _guarded(self, fn: Callable[..., None], *args: Any) -> None:
        try:
            fn(*args)
        except Exception:  # the one boundary: log, count, keep flying
            self.core.counters["errors"] += 1
            log.exception("%s - Error in the command worker", self.core.drone_id)
