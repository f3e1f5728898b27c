"""``/ws/fleet``: authorise, then hand the socket to the process's live hub (fleet.live.hub).

Frames sent to the client (JSON text):
- ``{"type": "snapshot", "part": i, "parts": n, "drones": {id: {"record": {...}, "telemetry": {...}}}}``
  first: the fleet in ``n`` consecutive parts (nothing comes between them), each a share of the drones;
- ``{"type": "telemetry", "drones": {id: <telemetry message>, ...}}``, at most
  ``FLEETDECK_WS_MAX_RATE_HZ`` times a second per drone;
- ``{"type": "events", "events": [<event_to_dict(...)>, ...]}``: state changes, commands, log lines,
  in order, every event waiting when the frame is sent;
- ``{"type": "dropped", "count": n, "total": N}``: telemetry samples lost because this client was slow;
- ``{"type": "live", "ok": false|true}``: the ground lost / regained its Redis subscription.
Close codes: 4401 not authenticated, 4403 no viewer role, 4008 too slow (events piled up, or a frame
not taken for ``FLEETDECK_WS_SEND_STALL_S``), 4011 Redis
unavailable or a frame the server could not send. 4401 and 4403 also come later, when a check every
``FLEETDECK_WS_AUTH_RECHECK_S`` finds the token deleted, the user deactivated or logged out, or the
role withdrawn. The client sends nothing; whatever it sends is ignored.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any, cast

from autobahn.exception import Disconnected
from channels.generic.websocket import AsyncWebsocketConsumer
from django.conf import settings

from fleet.live.auth import authorise, chosen_subprotocol, reauthorise
from fleet.live.coalesce import LiveLimits
from fleet.live.codes import CLOSE_UNAVAILABLE
from fleet.live.flow import SCOPE_KEY, WriteFlow
from fleet.live.hub import LiveClient, LiveUnavailable, hub_for

log = logging.getLogger("fleet.live")


def live_limits() -> LiveLimits:
    return LiveLimits(
        max_rate_hz=settings.FLEETDECK_WS_MAX_RATE_HZ,
        min_gap_s=settings.FLEETDECK_WS_MIN_GAP_MS / 1000.0,
        max_backlog=settings.FLEETDECK_WS_MAX_BACKLOG,
        max_events=settings.FLEETDECK_WS_MAX_EVENTS,
        send_stall_s=settings.FLEETDECK_WS_SEND_STALL_S,
    )


class FleetConsumer(AsyncWebsocketConsumer):
    # No channel layer: fan-out is the hub's, in-process (a layer channel per socket would cost a
    # Redis connection and ~460 us per message).
    channel_layer_alias = "fleetdeck-live-has-no-channel-layer"

    live: LiveClient | None = None
    _rechecks: asyncio.Task[None] | None = None

    async def connect(self) -> None:
        verdict = await authorise(self.scope)
        await self.accept(chosen_subprotocol(self.scope))
        if verdict.close_code is not None:
            await self.close(code=verdict.close_code)
            return
        hub = hub_for(settings.REDIS_URL, live_limits())
        try:
            self.live = await hub.attach(self._send_text, self._close_soon)
        except LiveUnavailable as exc:
            log.error("refusing a websocket: %s", exc)
            await self.close(code=CLOSE_UNAVAILABLE)
            return
        self._rechecks = asyncio.get_running_loop().create_task(self._recheck_access(verdict.user))

    async def _recheck_access(self, user: Any) -> None:
        """Close the stream once its client may no longer have it. When the database cannot be
        asked, the stream stays (operators keep their live view through a database hiccup) and
        the next check tries again."""
        while True:
            await asyncio.sleep(settings.FLEETDECK_WS_AUTH_RECHECK_S)
            try:
                verdict = await reauthorise(self.scope)
            except Exception:
                log.warning("could not recheck the access of %s's websocket", user, exc_info=True)
                continue
            if verdict.close_code is not None:
                log.info("closing the websocket of %s (%d): access withdrawn", user, verdict.close_code)
                await self.close(code=verdict.close_code)
                return

    async def _send_text(self, text: str) -> None:
        # While the server still holds earlier frames for a slow client, the next waits in the
        # hub's outbox (bounded: the oldest telemetry is dropped, counted and announced).
        flow = cast("WriteFlow | None", self.scope.get(SCOPE_KEY))  # set by ServerWriteFlow
        if flow is not None:
            await flow.writable()
        try:
            await self.send(text_data=text)
        except Disconnected:
            # The client closed while the frame was on its way; its disconnect, which comes next,
            # ends the stream. Any other failure is the hub's to log and close on.
            return

    def _close_soon(self, code: int) -> None:
        asyncio.get_running_loop().create_task(self.close(code=code))

    async def disconnect(self, code: int) -> None:
        if self._rechecks is not None:
            self._rechecks.cancel()
        if self.live is not None:
            live, self.live = self.live, None
            await live.hub.detach(live)

    async def receive(self, text_data: str | None = None, bytes_data: bytes | None = None, **_: Any) -> None:
        """The stream is one-way; commands go through ``POST /api/drones/{id}/cmd``."""
