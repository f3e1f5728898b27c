"""Who may open ``/ws/fleet``, and keep it open: a logged-in user (session cookie) or an API client
with its token, holding the viewer role or a higher one (accounts.roles).

API clients give the token as the ``token`` query parameter or, better (query strings end up in
proxy logs), as a ``token.<key>`` entry of ``Sec-WebSocket-Protocol`` next to ``fleetdeck``, the
subprotocol the server answers with. A token that is given but unknown is refused even when a
session cookie comes along: the client asked to be that token's owner.

A websocket lives for hours, so the verdict is asked again while it is open (:func:`reauthorise`,
from the database as it is then): a deleted token, a deactivated user, a session that was logged
out (or whose password changed) and a withdrawn role each end the stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib import import_module
from types import SimpleNamespace
from typing import Any
from urllib.parse import parse_qs

from channels.db import database_sync_to_async
from django.conf import settings

from accounts.roles import Role, has_role
from accounts.tokens import user_of_token
from fleet.live.codes import CLOSE_FORBIDDEN, CLOSE_UNAUTHENTICATED

SUBPROTOCOL = "fleetdeck"
TOKEN_SUBPROTOCOL_PREFIX = "token."


@dataclass(frozen=True, slots=True)
class Verdict:
    """The outcome of :func:`authorise`: ``close_code`` is None when the client may stay."""

    user: Any
    close_code: int | None
    via_token: bool


def token_from_scope(scope: Mapping[str, Any]) -> str | None:
    for protocol in scope.get("subprotocols") or []:
        if protocol.startswith(TOKEN_SUBPROTOCOL_PREFIX):
            return protocol[len(TOKEN_SUBPROTOCOL_PREFIX) :]
    values = parse_qs(scope.get("query_string", b"").decode("latin1")).get("token")
    return values[-1] if values else None


def chosen_subprotocol(scope: Mapping[str, Any]) -> str | None:
    """``fleetdeck`` when the client offered it (never echo the token entry)."""
    return SUBPROTOCOL if SUBPROTOCOL in (scope.get("subprotocols") or []) else None


def _user_of_session(scope: Mapping[str, Any]) -> Any:
    """The session's user as the session store says now, not as it was at the handshake (the
    scope's session object keeps what it read then). Django's own check, password hash included."""
    from django.contrib import auth

    session = scope.get("session")
    if session is None or session.session_key is None:
        return None
    fresh = import_module(settings.SESSION_ENGINE).SessionStore(session.session_key)
    # get_user reads only the request's session; the stubs ask for a whole request.
    return auth.get_user(SimpleNamespace(session=fresh))  # type: ignore[arg-type]


def _verdict(user: Any, via_token: bool) -> Verdict:
    if user is None or not user.is_authenticated or not user.is_active:
        return Verdict(None, CLOSE_UNAUTHENTICATED, via_token)
    if not has_role(user, Role.VIEWER):
        return Verdict(user, CLOSE_FORBIDDEN, via_token)
    return Verdict(user, None, via_token)


@database_sync_to_async
def authorise(scope: Mapping[str, Any]) -> Verdict:
    """At the handshake and while the socket is open: the token's user, or the session's, as the
    database holds them now, and the role, in one trip to the database thread. (Channels'
    AuthMiddleware would load the session's user in a trip of its own before this one, even for a
    token: on a busy host each trip waits for that one thread behind the HTTP requests, measured
    20-200 ms before a 1,000-drone snapshot could start.)"""
    key = token_from_scope(scope)
    return _verdict(user_of_token(key) if key else _user_of_session(scope), key is not None)


#: While the socket is open the rules are the same, asked again.
reauthorise = authorise
