"""The websocket's defence against cross-site hijacking, without locking out API clients.

A browser always sends ``Origin`` on a websocket handshake, and only a browser can be made to ride
on someone's session cookie by another page -- a page of another port of the same host included,
since cookies are not bound to a port. So a handshake that carries an ``Origin`` is accepted only
when that origin is

- the ground station's own: the scheme, host and port of the handshake itself (its ``Host``
  header, which must be one of ``ALLOWED_HOSTS``; ``ws`` goes with ``http`` and ``wss`` with
  ``https``, a missing port is the scheme's default), or
- listed in ``CSRF_TRUSTED_ORIGINS``, as Django's CSRF check trusts it for forms
  (``https://fleet.example.org``, ``https://*.example.org``). Behind a TLS proxy the web server
  sees a plain ``ws`` handshake, so the public ``https`` origin is one of these.

A client without ``Origin`` goes on to authenticate like any API client (with its token). A refused
handshake is answered here (HTTP 403), without starting a consumer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from django.conf import settings
from django.http.request import validate_host

_DEFAULT_PORTS = {"http": 80, "https": 443}
#: The page scheme that goes with a websocket scheme.
_PAGE_SCHEME = {"ws": "http", "wss": "https"}
_DEBUG_HOSTS = [".localhost", "127.0.0.1", "[::1]"]  # what Django allows when DEBUG is on


@dataclass(frozen=True, slots=True)
class Origin:
    """A web origin, normalised: lowercase scheme and host, the port always explicit."""

    scheme: str
    host: str
    port: int


def parse_origin(value: str) -> Origin | None:
    """``scheme://host[:port]`` as a browser sends it in ``Origin``; None for anything else
    (``null``, a path, credentials, an unknown scheme, a bad port)."""
    try:
        parts = urlsplit(value)
        port = parts.port
    except ValueError:
        return None
    scheme = parts.scheme.lower()
    if scheme not in _DEFAULT_PORTS or not parts.hostname or "@" in parts.netloc:
        return None
    if parts.path or parts.query or parts.fragment:
        return None
    return Origin(scheme, parts.hostname.lower(), port or _DEFAULT_PORTS[scheme])


def _header(scope: dict[str, Any], name: bytes) -> str | None:
    value = next((v for n, v in scope.get("headers", []) if n == name), None)
    return None if value is None else value.decode("latin1")


def own_origin(scope: dict[str, Any], allowed_hosts: list[str]) -> Origin | None:
    """The origin of the handshake itself, from its ``Host`` header and scheme; None when the
    host is missing, malformed or not allowed."""
    host = _header(scope, b"host")
    if host is None:
        return None
    page_scheme = _PAGE_SCHEME.get(str(scope.get("scheme", "ws")).lower())
    try:
        parts = urlsplit(f"//{host}")
        port = parts.port
    except ValueError:
        return None
    if page_scheme is None or not parts.hostname or parts.netloc != host or "@" in host:
        return None
    name = parts.hostname.lower()
    if not validate_host(f"[{name}]" if ":" in name else name, allowed_hosts):
        return None
    return Origin(page_scheme, name, port or _DEFAULT_PORTS[page_scheme])


@dataclass(frozen=True, slots=True)
class _Trusted:
    """One ``CSRF_TRUSTED_ORIGINS`` entry: an exact origin, or every subdomain of ``host``."""

    origin: Origin
    subdomains: bool

    @classmethod
    def parse(cls, entry: str) -> _Trusted:
        subdomains = "://*." in entry
        origin = parse_origin(entry.replace("://*.", "://", 1) if subdomains else entry)
        if origin is None:  # Django's system check refuses such entries too
            raise ValueError(f"CSRF_TRUSTED_ORIGINS entry {entry!r} is not an origin")
        return cls(origin, subdomains)

    def admits(self, origin: Origin) -> bool:
        mine = self.origin
        if (origin.scheme, origin.port) != (mine.scheme, mine.port):
            return False
        return origin.host == mine.host or (self.subdomains and origin.host.endswith(f".{mine.host}"))


class BrowserOriginValidator:
    """ASGI middleware: refuses a websocket handshake whose ``Origin`` is not ours (403)."""

    def __init__(
        self,
        application: Any,
        allowed_hosts: list[str] | None = None,
        trusted_origins: list[str] | None = None,
    ):
        self.application = application
        hosts = list(settings.ALLOWED_HOSTS) if allowed_hosts is None else allowed_hosts
        self._hosts = _DEBUG_HOSTS if settings.DEBUG and not hosts else hosts
        trusted = settings.CSRF_TRUSTED_ORIGINS if trusted_origins is None else trusted_origins
        self._trusted = [_Trusted.parse(entry) for entry in trusted]

    def allowed(self, scope: dict[str, Any], origin_header: str) -> bool:
        """Whether a handshake with ``scope`` may come from ``origin_header``."""
        origin = parse_origin(origin_header)
        if origin is None:
            return False
        if origin == own_origin(scope, self._hosts):
            return True
        return any(entry.admits(origin) for entry in self._trusted)

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> Any:
        origin = _header(scope, b"origin")
        if origin is None or self.allowed(scope, origin):
            return await self.application(scope, receive, send)
        message = await receive()
        if message["type"] == "websocket.connect":
            await send({"type": "websocket.close"})  # before accept: the server answers 403
        return None
