"""The websocket's defence against cross-site hijacking, without locking out API clients.

Channels' ``AllowedHostsOriginValidator`` refuses every handshake without an ``Origin`` header,
which shuts out scripts authenticating with a token. A browser always sends ``Origin``, and only a
browser can be made to ride on someone's session cookie by another site, so: an ``Origin`` must
match ``ALLOWED_HOSTS``; a client without one goes on to authenticate like any API client. A
refused handshake is answered here (HTTP 403), without starting a consumer.
"""

from __future__ import annotations

from typing import Any
from urllib.parse import urlparse

from channels.security.websocket import OriginValidator
from django.conf import settings

_DEBUG_HOSTS = ["localhost", "127.0.0.1", "[::1]"]


class BrowserOriginValidator:
    def __init__(self, application: Any, allowed_hosts: list[str] | None = None):
        self.application = application
        hosts = list(settings.ALLOWED_HOSTS) if allowed_hosts is None else allowed_hosts
        if settings.DEBUG and not hosts:
            hosts = _DEBUG_HOSTS  # what Django itself allows when DEBUG is on
        self._rules = OriginValidator(application, hosts)

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> Any:
        origin = next((value for name, value in scope.get("headers", []) if name == b"origin"), None)
        if origin is None or self._allowed(origin.decode("latin1")):
            return await self.application(scope, receive, send)
        message = await receive()
        if message["type"] == "websocket.connect":
            await send({"type": "websocket.close"})  # before accept: the server answers 403
        return None

    def _allowed(self, origin: str) -> bool:
        try:
            parsed = urlparse(origin)
        except ValueError:
            return False
        return self._rules.valid_origin(parsed)
