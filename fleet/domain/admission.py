"""Whether the ground sends a command to a drone now (docs/reference.md).

One function per question, raising the typed errors of :mod:`fleet.domain.errors`; the REST layer
maps them to 404/409 in one place, the mission side to its causes. The command itself must already be
valid (``agent.protocol.validate_command``): these rules look at the drone, not at the parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fleet.domain.descriptions import ALERT_TEXT
from fleet.domain.drone import Drone, DroneState
from fleet.domain.errors import (
    DroneAssignedToMission,
    DroneInErrorState,
    DroneInManualMode,
    DroneNotAssignable,
    DroneNotForgettable,
    DroneNotFound,
    DroneNotInMission,
    DroneTimedOut,
)
from fleet.domain.events import CommandSource, SourceKind

#: Commands admitted whatever the drone's state or mission: bringing it home must stay possible.
FAILSAFE_COMMANDS = frozenset({"return"})


def check_command(
    drone_id: str,
    drone: Drone | None,
    command: Mapping[str, Any],
    source: CommandSource,
    *,
    now_ms: int | None = None,
    drone_timeout_ms: int | None = None,
) -> Drone:
    """Return the drone if ``command`` from ``source`` may be sent to it now, else raise.

    Rules, in order:

    1. no such drone → :class:`DroneNotFound` (404), whatever the command;
    2. ``return`` → admitted, always: bringing a drone home must stay possible;
    3. timed out — state ``unknown``, or silent for longer than ``drone_timeout_ms`` when the
       caller passes the clock (the record may predate the monitor's next tick) →
       :class:`DroneTimedOut`;
    4. state ``error`` → :class:`DroneInErrorState`, naming the errors;
    5. state ``manual`` → :class:`DroneInManualMode`;
    6. assigned to a mission and the source is not that mission → :class:`DroneAssignedToMission`;
    7. a mission commanding a drone it was not assigned → :class:`DroneNotInMission` (a drone is
       assigned to a mission before the mission controls it).
    """
    if drone is None:
        raise DroneNotFound(f"no drone {drone_id!r} has been seen by the ground station", drone_id=drone_id)
    cmd = command["cmd"]
    if cmd in FAILSAFE_COMMANDS:
        return drone
    _check_commandable(drone, now_ms, drone_timeout_ms, f"cannot take {cmd!r}")
    if drone.mission_id is not None and source.mission_id != drone.mission_id:
        raise DroneAssignedToMission(
            f"{drone.drone_id} is assigned to mission {drone.mission_id}: only that mission may "
            f"command it (or send 'return')",
            drone_id=drone.drone_id,
            missionId=drone.mission_id,
        )
    if source.kind is SourceKind.MISSION and drone.mission_id != source.mission_id:
        raise DroneNotInMission(
            f"{drone.drone_id} is not assigned to mission {source.mission_id}",
            drone_id=drone.drone_id,
            missionId=source.mission_id,
        )
    return drone


def check_assignable(
    drone_id: str,
    drone: Drone | None,
    mission_id: str,
    *,
    now_ms: int | None = None,
    drone_timeout_ms: int | None = None,
) -> Drone:
    """Return the drone if ``mission_id`` may take it (``assignableToMission``), else raise:
    :class:`DroneNotFound`, the state conflicts of :func:`check_command`, or
    :class:`DroneNotAssignable` when another mission holds it. Re-assigning to the same mission
    is allowed, so a mission side that retries is harmless."""
    if drone is None:
        raise DroneNotFound(f"no drone {drone_id!r} has been seen by the ground station", drone_id=drone_id)
    _check_commandable(drone, now_ms, drone_timeout_ms, "cannot be assigned")
    if drone.mission_id not in (None, mission_id):
        raise DroneNotAssignable(
            f"{drone.drone_id} is already assigned to mission {drone.mission_id}",
            drone_id=drone.drone_id,
            missionId=drone.mission_id,
        )
    return drone


def check_release(drone_id: str, drone: Drone | None, mission_id: str) -> Drone:
    """Return the drone if ``mission_id`` holds it and so may revoke it, else raise."""
    if drone is None:
        raise DroneNotFound(f"no drone {drone_id!r} has been seen by the ground station", drone_id=drone_id)
    if drone.mission_id != mission_id:
        raise DroneNotInMission(
            f"{drone.drone_id} is not assigned to mission {mission_id}",
            drone_id=drone.drone_id,
            missionId=mission_id,
        )
    return drone


def check_forgettable(drone_id: str, drone: Drone | None) -> Drone:
    """Return the drone if an admin may remove it from the ground station, else raise.

    Only a drone the ground has stopped hearing from (timed out, or never heard from its agent)
    and that no mission holds: a drone still sending would register again with its next message,
    and a mission would lose its drone without being told."""
    if drone is None:
        raise DroneNotFound(f"no drone {drone_id!r} has been seen by the ground station", drone_id=drone_id)
    if drone.mission_id is not None:
        raise DroneNotForgettable(
            f"{drone.drone_id} is assigned to mission {drone.mission_id}: the mission must release it first",
            drone_id=drone.drone_id,
            missionId=drone.mission_id,
        )
    if not drone.timed_out and drone.last_message_ms is not None:
        raise DroneNotForgettable(
            f"{drone.drone_id} is still sending: it would register again with its next message; "
            "forget it once it has timed out",
            drone_id=drone.drone_id,
        )
    return drone


def _check_commandable(drone: Drone, now_ms: int | None, timeout_ms: int | None, what: str) -> None:
    """The state rules shared by commands and assignment (rules 3-5 of :func:`check_command`)."""
    silent = (
        now_ms is not None
        and timeout_ms is not None
        and drone.last_message_ms is not None
        and now_ms - drone.last_message_ms > timeout_ms
    )
    if drone.state is DroneState.UNKNOWN or silent:
        if drone.telemetry is None and not drone.timed_out:
            why = "it has sent no telemetry yet"
        else:
            why = "it timed out (no message received recently)"
        raise DroneTimedOut(f"{drone.drone_id} {what}: {why}", drone_id=drone.drone_id)
    if drone.state is DroneState.ERROR:
        errors = ", ".join(ALERT_TEXT[e].lower() for e in drone.errors) or "errors"
        raise DroneInErrorState(
            f"{drone.drone_id} {what}: it is in error state ({errors}); only 'return' is accepted",
            drone_id=drone.drone_id,
            errors=[str(e) for e in drone.errors],
        )
    if drone.state is DroneState.MANUAL:
        raise DroneInManualMode(
            f"{drone.drone_id} {what}: a pilot is flying it manually; only 'return' is accepted",
            drone_id=drone.drone_id,
        )
