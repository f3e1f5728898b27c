"""Submitting a command through the API: validate, check the bridge runs, send, optionally wait.

The admission rules (404/409) are the fleet client's (``check_command`` of fleet/domain); this
module only adds what is particular to an HTTP client: who it is, and the bridge being up.
"""

from __future__ import annotations

from typing import Any, Literal

from rest_framework.authentication import TokenAuthentication
from rest_framework.request import Request

from fleet.client import FleetClient
from fleet.domain.events import CommandSource, SourceKind


def command_source(request: Request) -> CommandSource:
    """Who sends the command, for the audit trail: the user, or the API token of that user."""
    kind = (
        SourceKind.TOKEN
        if isinstance(request.successful_authenticator, TokenAuthentication)
        else SourceKind.USER
    )
    return CommandSource(kind, request.user.get_username())


def submit_command(
    client: FleetClient,
    drone_id: str,
    body: Any,
    source: CommandSource,
    *,
    wait: Literal["start", "end"] | None = None,
    timeout_s: float = 10.0,
) -> dict[str, Any]:
    """Send ``body`` to ``drone_id``; returns ``{"cmdId"}`` (and ``"status"`` when waiting).

    The client raises ProtocolError (400) before anything else, so a malformed command is
    reported as such even when the bridge is down; then BridgeNotRunning (503,
    fleet.api.exceptions), DroneNotFound (404) and DroneConflict (409).
    """
    if wait is None:
        return {"cmdId": client.send_command(drone_id, body, source, require_bridge=True)}
    cmd_id, status = client.send_and_wait(
        drone_id, body, source, until=wait, timeout_s=timeout_s, require_bridge=True
    )
    return {"cmdId": cmd_id, "status": status}
