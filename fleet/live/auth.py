"""Who may open ``/ws/fleet``: a logged-in user (session cookie) or an API client with its token,
holding the viewer role or a higher one (accounts.roles).

API clients give the token as the ``token`` query parameter or, better (query strings end up in
proxy logs), as a ``token.<key>`` entry of ``Sec-WebSocket-Protocol`` next to ``fleetdeck``, the
subprotocol the server answers with. A token that is given but unknown is refused even when a
session cookie comes along: the client asked to be that token's owner.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs

from channels.db import database_sync_to_async

from accounts.roles import Role, has_role

SUBPROTOCOL = "fleetdeck"
TOKEN_SUBPROTOCOL_PREFIX = "token."

#: Close codes sent after the handshake, so that the browser sees them (a refused handshake
#: reaches it as a bare HTTP 403).
CLOSE_UNAUTHENTICATED = 4401
CLOSE_FORBIDDEN = 4403
CLOSE_TOO_SLOW = 4008
CLOSE_UNAVAILABLE = 1011


@dataclass(frozen=True, slots=True)
class Verdict:
    """The outcome of :func:`authorise`: ``close_code`` is None when the client may stay."""

    user: Any
    close_code: int | None
    via_token: bool


def token_from_scope(scope: dict[str, Any]) -> str | None:
    for protocol in scope.get("subprotocols") or []:
        if protocol.startswith(TOKEN_SUBPROTOCOL_PREFIX):
            return protocol[len(TOKEN_SUBPROTOCOL_PREFIX) :]
    values = parse_qs(scope.get("query_string", b"").decode("latin1")).get("token")
    return values[-1] if values else None


def chosen_subprotocol(scope: dict[str, Any]) -> str | None:
    """``fleetdeck`` when the client offered it (never echo the token entry)."""
    return SUBPROTOCOL if SUBPROTOCOL in (scope.get("subprotocols") or []) else None


def _user_of_token(key: str) -> Any:
    from rest_framework.authtoken.models import Token

    token = Token.objects.select_related("user").filter(key=key).first()
    return token.user if token is not None else None


@database_sync_to_async
def authorise(scope: dict[str, Any]) -> Verdict:
    key = token_from_scope(scope)
    user = _user_of_token(key) if key else scope.get("user")
    if user is None or not user.is_authenticated or not user.is_active:
        return Verdict(None, CLOSE_UNAUTHENTICATED, key is not None)
    if not has_role(user, Role.VIEWER):
        return Verdict(user, CLOSE_FORBIDDEN, key is not None)
    return Verdict(user, None, key is not None)
