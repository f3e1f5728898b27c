"""The engine's one error type, and the one place fleet errors become mission causes.

Everything the supervisor does for a mission raises :class:`MissionAbort` when the mission must end:
a refused request answers the sandbox with the cause, and the first abort of a run is its outcome.
"""

from __future__ import annotations

from redis.exceptions import RedisError

from agent.protocol import ProtocolError
from fleet.client import BridgeNotRunning, BridgeTimeout
from fleet.domain import errors as fleet_errors
from missions.engine.causes import Cause


class MissionAbort(Exception):
    """End the mission with ``cause``; ``detail`` names the drone and what happened."""

    def __init__(self, cause: Cause, detail: str):
        super().__init__(detail)
        self.cause = cause
        self.detail = detail


def from_fleet_error(exc: Exception, doing: str) -> MissionAbort:
    """The abort for a fleet error met while ``doing`` (``"move drone01"``): an invalid command is a
    parsing failure, anything the fleet refuses or cannot do is a command failure."""
    if isinstance(exc, ProtocolError):
        return MissionAbort(Cause.CMD_PARSE, f"{doing}: {exc}")
    if isinstance(exc, fleet_errors.FleetDomainError):
        return MissionAbort(Cause.CMD_EXEC, f"{doing}: {exc.detail}")
    if isinstance(exc, BridgeNotRunning):
        return MissionAbort(Cause.CMD_EXEC, f"{doing}: the fleet bridge is not running")
    if isinstance(exc, BridgeTimeout):
        return MissionAbort(Cause.CMD_EXEC, f"{doing}: the fleet bridge did not answer")
    if isinstance(exc, RedisError):
        return MissionAbort(
            Cause.CMD_EXEC, f"{doing}: the fleet's Redis failed ({type(exc).__name__}: {exc})"
        )
    raise TypeError(f"not a fleet error: {exc!r}") from exc


#: What the supervisor catches around fleet calls (anything else is an engine bug: ``unexpected``).
FLEET_ERRORS = (ProtocolError, fleet_errors.FleetDomainError, BridgeNotRunning, BridgeTimeout, RedisError)
