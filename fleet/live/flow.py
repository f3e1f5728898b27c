"""Back-pressure from the web server's socket to the live stream of one websocket client.

An ASGI ``send`` tells the application nothing about the client's socket: daphne writes each frame
into its transport at once and returns, so a browser that reads slower than its stream (a bad
link, a busy tab) made daphne buffer the difference in memory (measured: +0.66 MB a second per
stalled client at 200 drones, +2-3 MB at 1,000), and the live hub's own bounded outbox, which drops
the oldest telemetry and tells the client, never came into play.

:class:`WriteFlow` is a Twisted push producer registered on daphne's transport for the connection:
Twisted pauses it while more than its buffer size (64 KiB) waits to be written and resumes it once
written. The consumer awaits :meth:`WriteFlow.writable` before each frame, so frames wait in the
hub's outbox, where the slow-client rules apply. :class:`ServerWriteFlow` is the ASGI middleware
that attaches it, as ``scope["fleetdeck.write_flow"]``.

Finding the transport relies on how daphne 4 calls an application (its ``send`` is
``functools.partial(server.handle_reply, protocol)``, the protocol an autobahn one with
``registerProducer``). Under a server that does not look like that, nothing is attached and one
warning says so: such a server's ``send`` must wait by itself (uvicorn's does), or the old
behaviour is back.
"""

from __future__ import annotations

import asyncio
import functools
import logging
from typing import Any

log = logging.getLogger("fleet.live")

SCOPE_KEY = "fleetdeck.write_flow"
_warned = False


class WriteFlow:
    """A Twisted ``IPushProducer`` whose state an asyncio task can wait on (daphne runs Twisted on
    the asyncio loop, so both are called in the loop's thread)."""

    def __init__(self) -> None:
        self._writable = asyncio.Event()
        self._writable.set()
        #: Times the server's buffer filled up (for logs and tests).
        self.pauses = 0

    # Twisted's IPushProducer, by its names.
    def pauseProducing(self) -> None:
        self.pauses += 1
        self._writable.clear()

    def resumeProducing(self) -> None:
        self._writable.set()

    def stopProducing(self) -> None:  # the connection is lost: let the sender finish
        self._writable.set()

    async def writable(self) -> None:
        """Return once the server's buffer for this client has room."""
        await self._writable.wait()


def attach(send: Any) -> WriteFlow | None:
    """A :class:`WriteFlow` registered on the transport behind daphne's ``send``, or None."""
    protocol = send.args[0] if isinstance(send, functools.partial) and send.args else None
    transport = getattr(protocol, "transport", None)
    if transport is None or not hasattr(transport, "registerProducer"):
        return None
    flow = WriteFlow()
    try:
        # The HTTP channel that upgraded the connection is still registered; it has no part in a
        # websocket (daphne has already disconnected it from the server), and a transport has one.
        if getattr(transport, "producer", None) is not None:
            transport.unregisterProducer()
        transport.registerProducer(flow, True)
    except Exception:  # another kind of transport (daphne's own TLS, say): the socket still works
        log.warning("no back-pressure for this websocket: its transport refused a producer", exc_info=True)
        return None
    return flow


class ServerWriteFlow:
    """ASGI middleware for websocket connections: puts the connection's :class:`WriteFlow` in the
    scope when the server has a transport to register it on."""

    def __init__(self, inner: Any):
        self.inner = inner

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> Any:
        global _warned  # noqa: PLW0603 -- one warning per process
        flow = attach(send)
        if flow is None and not _warned:
            _warned = True
            log.warning("websocket frames go to the server without back-pressure (fleet/live/flow.py)")
        return await self.inner({**scope, SCOPE_KEY: flow}, receive, send)
