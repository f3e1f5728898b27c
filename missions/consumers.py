"""``/ws/missions``: the missions' live events (:mod:`missions.live`), for pages following them.

Authorised as ``/ws/fleet`` is (a viewer's session or ``?token=``; close 4401/4403, also later
when a recheck every ``FLEETDECK_WS_AUTH_RECHECK_S`` finds the access withdrawn). ``?mission=<id>``
(repeatable) keeps only those missions' events. Frames:

- ``{"type": "live", "ok": true}`` once subscribed: every event committed from then on follows;
- ``{"type": "missions", "events": [...]}``: the events of one database commit, in order;
- ``{"type": "live", "ok": false, "detail": ...}``: the Redis subscription was lost (events
  published meanwhile are missed: read the missions again through the API at the next ``ok: true``).

The client sends nothing; whatever it sends is ignored.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any
from urllib.parse import parse_qs

import redis.asyncio as aioredis
from channels.generic.websocket import AsyncWebsocketConsumer
from django.conf import settings
from redis.exceptions import RedisError

from fleet.live.auth import authorise, chosen_subprotocol, reauthorise
from missions import keys

log = logging.getLogger("missions.live")

RETRY_S = 1.0


class MissionsConsumer(AsyncWebsocketConsumer):
    channel_layer_alias = "fleetdeck-missions-have-no-channel-layer"  # Redis pub/sub, read here
    _tasks: list[asyncio.Task[None]]

    async def connect(self) -> None:
        self._tasks = []
        verdict = await authorise(self.scope)
        await self.accept(chosen_subprotocol(self.scope))
        if verdict.close_code is not None:
            await self.close(code=verdict.close_code)
            return
        query = parse_qs(self.scope.get("query_string", b"").decode("latin-1"))
        self._only = set(query.get("mission", []))
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._relay()), loop.create_task(self._recheck_access())]

    async def _relay(self) -> None:
        client = aioredis.Redis.from_url(settings.REDIS_URL, decode_responses=True)
        try:
            while True:
                try:
                    async with client.pubsub(ignore_subscribe_messages=True) as pubsub:
                        await pubsub.subscribe(keys.LIVE)
                        await self.send(text_data='{"type":"live","ok":true}')
                        while True:
                            message = await pubsub.get_message(timeout=None)
                            if message is not None and message["type"] == "message":
                                await self._forward(message["data"])
                except (RedisError, OSError) as exc:
                    log.warning("the missions' live stream lost Redis: %s", exc)
                    detail = json.dumps(f"Redis subscription lost: {exc}")
                    await self.send(text_data=f'{{"type":"live","ok":false,"detail":{detail}}}')
                    await asyncio.sleep(RETRY_S)
        finally:
            with contextlib.suppress(RedisError, OSError):
                await client.aclose()

    async def _forward(self, data: str) -> None:
        if not self._only:
            await self.send(text_data=f'{{"type":"missions","events":{data}}}')
            return
        events = [e for e in json.loads(data) if e.get("missionId") in self._only]
        if events:
            await self.send(text_data=json.dumps({"type": "missions", "events": events}))

    async def _recheck_access(self) -> None:
        while True:
            await asyncio.sleep(settings.FLEETDECK_WS_AUTH_RECHECK_S)
            try:
                verdict = await reauthorise(self.scope)
            except Exception:
                log.warning("could not recheck a missions websocket's access", exc_info=True)
                continue
            if verdict.close_code is not None:
                await self.close(code=verdict.close_code)
                return

    async def disconnect(self, code: int) -> None:
        for task in self._tasks:
            task.cancel()

    async def receive(self, text_data: str | None = None, bytes_data: bytes | None = None, **_: Any) -> None:
        """The stream is one-way; missions are controlled through ``/api/missions``."""
