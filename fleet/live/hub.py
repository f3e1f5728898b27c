"""One Redis reader per process, fanning the bridge's publications out to the websocket clients
of that process (no Django here: asyncio and redis.asyncio only).

Why not the channel layer: a ``group_send`` per telemetry message cost ~460 us on this project's
2-core test machine, which saturates near 150 drones at 5 Hz. Here each web process subscribes once
to ``fd:telem-batch`` (all telemetry of one bridge pipeline in one message: fleet/bridge/batch.py)
and ``fd:events`` (docs/ground-contract.md) and hands every message to each
client's :class:`~fleet.live.coalesce.ClientStream`, which never blocks. Each client has its own
sender task, so a client whose socket is slow only delays itself; a send that fails (a frame the
server refuses, say) closes that client's socket with 4011 and a log line, and a send that waits
longer than ``send_stall_s`` (the server's buffer for a client that reads nothing) with 4008: a
client is never left open and silent.

If the Redis subscription breaks, messages published meanwhile are lost to the websocket: every
client is told (``{"type": "live", "ok": false}``, then ``ok: true`` with a fresh snapshot when the
reader is back), never left to believe it saw everything. A Redis that restarted empty is filled
again by the bridge, which then says so (``LiveStateRebuilt``): every client gets another snapshot.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import Awaitable, Callable, Iterable

import redis.asyncio as aioredis
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import RedisError
from redis.exceptions import TimeoutError as RedisTimeoutError

from fleet.bridge import batch as telemetry_batch
from fleet.bridge import keys
from fleet.domain.env import redacted
from fleet.live.coalesce import ClientStream, LiveLimits
from fleet.live.codes import CLOSE_TOO_SLOW, CLOSE_UNAVAILABLE
from fleet.live.snapshot import read_snapshot

log = logging.getLogger("fleet.live")

SUBSCRIBE_TIMEOUT_S = 5.0
RETRY_S = 1.0
#: Messages handled between two yields to the event loop (~60 us each: a few ms of other work waits).
YIELD_EVERY = 50
#: In the text of the bridge's ``LiveStateRebuilt`` event (fleet/domain/events.py), after which every
#: client gets a new snapshot.
REBUILT_MARK = '"event":"LiveStateRebuilt"'
#: The name of the hub's Redis connections (``CLIENT LIST``): one per web process with clients.
HUB_CLIENT_NAME = "fleetdeck-live-hub"

Send = Callable[[str], Awaitable[None]]
#: Closes the client's socket with a close code (it cannot be awaited where the hub decides it).
Close = Callable[[int], None]


class LiveUnavailable(RuntimeError):
    """The hub could not subscribe to Redis in time."""


class LiveClient:
    """One connected websocket as the hub sees it: its stream, its sender task, its flush timer."""

    def __init__(self, hub: Hub, send: Send, close_socket: Close):
        self.hub = hub
        self.stream = ClientStream(hub.limits, hub.loop.time())
        self._send = send
        self._close_socket = close_socket
        self._wake = asyncio.Event()
        self._flush_handle: asyncio.TimerHandle | None = None
        self._closed = False
        self._task = hub.loop.create_task(self._send_loop(), name="fleet-live-sender")

    # Called by the hub's reader, in the event loop; nothing here awaits.
    def telemetry(self, drone_id: str, raw: str) -> None:
        if (due := self.stream.offer_telemetry(drone_id, raw)) is not None:
            self._flush_by(due)

    def event(self, raw: str) -> None:
        self.stream.offer_event(raw)
        if self.stream.overflowed:
            self._overflow()
            return
        self._wake.set()

    def control(self, text: str) -> None:
        self.stream.offer_control(text)
        self._wake.set()

    def snapshot(self, frames: list[str]) -> None:
        """The parts of a snapshot; the first lets the telemetry waiting for it go."""
        self.stream.offer_snapshot(frames)
        self._wake.set()
        if (due := self.stream.next_flush_at()) is not None:
            self._flush_by(due)

    def _flush_by(self, due: float) -> None:
        """Have the flush timer fire at ``due`` at the latest: a timer set later (for a
        rate-limited drone, say) is moved forward."""
        handle = self._flush_handle
        if self._closed or (handle is not None and handle.when() <= due):
            return
        if handle is not None:
            handle.cancel()
        self._flush_handle = self.hub.loop.call_at(due, self._flush)

    def _flush(self) -> None:
        self._flush_handle = None
        if self.stream.flush(self.hub.loop.time()):
            self._wake.set()
        if (due := self.stream.next_flush_at()) is not None:
            self._flush_by(due)

    def _overflow(self) -> None:
        if not self._closed:
            log.warning(
                "websocket client let %d events pile up: disconnecting it", self.hub.limits.max_events
            )
            self.close()
            self._close_socket(CLOSE_TOO_SLOW)

    async def _send_loop(self) -> None:
        while True:
            text = self.stream.pop_frame()
            if text is None:
                self._wake.clear()
                await self._wake.wait()
                continue
            try:
                await asyncio.wait_for(self._send(text), self.hub.limits.send_stall_s)
            except TimeoutError:
                log.warning(
                    "websocket client took no frame for %g s (%d frames waiting): disconnecting it",
                    self.hub.limits.send_stall_s,
                    self.stream.backlog(),
                )
                self.close()  # this task ends here
                self._close_socket(CLOSE_TOO_SLOW)
                return
            except Exception:
                log.exception(
                    "could not send a %d-character frame to a websocket client: closing it", len(text)
                )
                self.close()  # this task ends here
                self._close_socket(CLOSE_UNAVAILABLE)
                return

    def close(self) -> None:
        self._closed = True
        if self._flush_handle is not None:
            self._flush_handle.cancel()
            self._flush_handle = None
        self._task.cancel()


class _Subscription:
    """One Redis connection and the task reading it: made for a hub with clients, closed when
    the last one leaves, never reused. Whoever closes one closes only its own connection and task,
    however many subscriptions have come and gone meanwhile (clients that come while one closes
    get a new one)."""

    def __init__(self, hub: Hub):
        self.redis = aioredis.Redis.from_url(
            hub.redis_url, decode_responses=True, client_name=HUB_CLIENT_NAME
        )
        self.subscribed = asyncio.Event()
        self.up = False
        self.task = hub.loop.create_task(hub._read(self), name="fleet-live-reader")

    async def close(self) -> None:
        self.task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self.task
        with contextlib.suppress(RedisError, OSError):
            await self.redis.aclose()


class Hub:
    """The reader of one event loop and Redis URL; started by the first client, stopped with the last."""

    def __init__(self, redis_url: str, limits: LiveLimits, loop: asyncio.AbstractEventLoop):
        self.redis_url = redis_url
        self.limits = limits
        self.loop = loop
        self.clients: set[LiveClient] = set()
        self._subscription: _Subscription | None = None

    async def attach(self, send: Send, close_socket: Close) -> LiveClient:
        """Register a client, with a snapshot of the fleet as its first frames; the subscription is
        live before the snapshot is read, so nothing falls between the two, and what arrives
        meanwhile waits behind it. Whatever ends this early (Redis, a timeout, the connection
        cancelled) leaves the client unregistered."""
        if self._subscription is None:
            self._subscription = _Subscription(self)
        subscription = self._subscription
        client = LiveClient(self, send, close_socket)
        self.clients.add(client)
        try:
            await asyncio.wait_for(subscription.subscribed.wait(), SUBSCRIBE_TIMEOUT_S)
            client.snapshot(await self.snapshot(subscription.redis, [client]))
        except BaseException as exc:
            unused = self._unregister(client)  # at once: a second cancellation cannot skip it
            if unused is not None:
                await asyncio.shield(unused.close())
            if isinstance(exc, (TimeoutError, RedisError)):
                raise LiveUnavailable(
                    f"Redis at {redacted(self.redis_url)} is not answering: {exc!r}"
                ) from None
            raise
        return client

    async def detach(self, client: LiveClient) -> None:
        unused = self._unregister(client)
        if unused is not None:
            await unused.close()

    def _unregister(self, client: LiveClient) -> _Subscription | None:
        """Forget the client; the subscription, when it was the last one, is the caller's to close."""
        client.close()
        self.clients.discard(client)
        if self.clients or self._subscription is None:
            return None
        subscription, self._subscription = self._subscription, None
        return subscription

    @staticmethod
    async def snapshot(redis: aioredis.Redis, clients: Iterable[LiveClient]) -> list[str]:
        """The parts of ``{"type": "snapshot", "drones": {id: {"record": ..., "telemetry": ...}}}``
        from Redis (fleet.live.snapshot), for ``clients``, whose telemetry not yet flushed it
        replaces."""
        for client in clients:
            client.stream.drop_pending()
        return await read_snapshot(redis)

    async def _read(self, subscription: _Subscription) -> None:
        """Subscribe and dispatch until cancelled, resubscribing after a failure: a message the
        reader cannot handle is a lost subscription too (clients are told), never a dead reader."""
        while True:
            pubsub = subscription.redis.pubsub(ignore_subscribe_messages=True)
            try:
                await pubsub.subscribe(keys.TELEMETRY_BATCH, keys.EVENTS)
                if not subscription.up and subscription.subscribed.is_set():
                    await self._announce_up(subscription.redis)
                subscription.up = True
                subscription.subscribed.set()
                await self._dispatch(pubsub, subscription.redis)
            except Exception as exc:
                if isinstance(exc, (RedisConnectionError, RedisTimeoutError, OSError)):
                    if subscription.up:
                        log.error("live push lost its Redis subscription, retrying: %s", exc)
                else:
                    log.exception("live push failed, subscribing again")
                if subscription.up:
                    self._announce_down(str(exc))
                subscription.up = False
                await asyncio.sleep(RETRY_S)
            finally:
                with contextlib.suppress(RedisError, OSError):
                    await pubsub.aclose()

    async def _dispatch(self, pubsub: aioredis.client.PubSub, redis: aioredis.Redis) -> None:
        handled = 0
        while True:
            message = await pubsub.get_message(timeout=None)
            if message is None:
                continue
            handled += 1
            if handled % YIELD_EVERY == 0:
                # A read that finds its data already buffered never suspends: without this, a burst
                # of thousands of messages (the bridge catching up) would hold back every flush
                # timer and sender of this loop until the burst is parsed.
                await asyncio.sleep(0)
            if message["type"] != "message":
                continue
            if message["channel"] == keys.TELEMETRY_BATCH:
                for drone_id, raw in telemetry_batch.decode(message["data"]):
                    for client in self.clients:
                        client.telemetry(drone_id, raw)
            else:
                raw = message["data"]
                for client in list(self.clients):
                    client.event(raw)
                if REBUILT_MARK in raw:
                    # Redis had restarted empty: a snapshot sent meanwhile may have missed drones.
                    snapshot = await self.snapshot(redis, list(self.clients))
                    for client in list(self.clients):
                        client.snapshot(snapshot)

    def _announce_down(self, detail: str) -> None:
        text = json.dumps({"type": "live", "ok": False, "detail": f"Redis subscription lost: {detail}"})
        for client in self.clients:
            client.control(text)

    async def _announce_up(self, redis: aioredis.Redis) -> None:
        snapshot = await self.snapshot(redis, list(self.clients))
        for client in self.clients:
            client.control('{"type":"live","ok":true}')
            client.snapshot(snapshot)


_hubs: dict[tuple[int, str], Hub] = {}


def hub_for(redis_url: str, limits: LiveLimits) -> Hub:
    """The hub of the running event loop for ``redis_url`` (one per daphne process in practice;
    tests run several loops one after the other)."""
    loop = asyncio.get_running_loop()
    key = (id(loop), redis_url)
    hub = _hubs.get(key)
    if hub is None or hub.loop is not loop or loop.is_closed():
        for stale in [k for k, h in _hubs.items() if h.loop.is_closed()]:
            del _hubs[stale]
        hub = _hubs[key] = Hub(redis_url, limits, loop)
    return hub
