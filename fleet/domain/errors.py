"""The typed errors of the ground domain: one hierarchy, each error with a stable ``code``.

Two families cross a boundary and are mapped in exactly one place each:

- :class:`MessageRejected`: a schema-valid message the status updater still refuses (a clock far
  off the ground's); the bridge drops it, counts it by ``code`` and logs it.
- :class:`CommandNotAdmitted`: a command the ground will not send now. The REST layer maps
  :class:`DroneNotFound` to 404 and every :class:`DroneConflict` to 409 with ``detail``; the mission
  side maps them to the mission cause ``cmd_exec``.

Messages name the drone and say why, so an operator reading a 409 knows what to do.
"""

from __future__ import annotations

from typing import Any, ClassVar


class FleetDomainError(Exception):
    """Base of every error raised by ``fleet.domain``."""

    code: ClassVar[str] = "fleet_error"

    def __init__(self, detail: str, *, drone_id: str | None = None, **data: Any):
        self.detail = detail
        self.drone_id = drone_id
        self.data = data
        super().__init__(detail)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form for API error bodies and logs."""
        body: dict[str, Any] = {"code": self.code, "detail": self.detail}
        if self.drone_id is not None:
            body["droneId"] = self.drone_id
        body.update(self.data)
        return body


class MessageRejected(FleetDomainError):
    """A valid-looking message from a drone that the updater refuses to apply."""

    code = "message_rejected"


class TimestampSkew(MessageRejected):
    """The message's timestamp is further from the ground clock than ``max_clock_skew_ms``."""

    code = "timestamp_skew"


class FleetFull(MessageRejected):
    """A message from a drone never seen, when the ground already keeps ``max_drones`` drones."""

    code = "fleet_full"


class CommandNotAdmitted(FleetDomainError):
    """The ground will not send this command to this drone now."""

    code = "command_not_admitted"


class DroneNotFound(CommandNotAdmitted):
    """No drone with this id has ever sent a message to this ground station (HTTP 404)."""

    code = "drone_not_found"


class DroneConflict(CommandNotAdmitted):
    """The drone exists but cannot take the command now (HTTP 409)."""

    code = "drone_conflict"


class DroneTimedOut(DroneConflict):
    """The drone is in state unknown: timed out, or no telemetry received yet."""

    code = "drone_timed_out"


class DroneInErrorState(DroneConflict):
    """The drone has errors (critical battery, failed health check)."""

    code = "drone_error_state"


class DroneInManualMode(DroneConflict):
    """A pilot is flying the drone with the remote control."""

    code = "drone_manual_mode"


class DroneAssignedToMission(DroneConflict):
    """The drone works for a mission and the command does not come from that mission."""

    code = "drone_assigned_to_mission"


class DroneNotInMission(DroneConflict):
    """A mission commands (or releases) a drone that is not assigned to it."""

    code = "drone_not_in_mission"


class DroneNotAssignable(DroneConflict):
    """A mission asks for a drone that is unavailable or already works for another mission."""

    code = "drone_not_assignable"


class DroneNotForgettable(DroneConflict):
    """An admin asks to forget a drone that still sends, or that a mission holds."""

    code = "drone_not_forgettable"
