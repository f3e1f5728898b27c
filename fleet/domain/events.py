"""What the status updater reports, as typed events the bridge dispatches.

The bridge routes each kind to one place: :class:`LogLine` to the event log (database), the state and
command events to Redis and the websocket, :class:`CommandUpdate` also to whoever waits on its
``cmd_id``, and :class:`MissionEndRequested`, :class:`CriticalBatteryReturn`, :class:`SensorLost` to
the mission side. ``at_ms`` is the ground clock when the updater produced the event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import DroneState


class SourceKind(StrEnum):
    """Who sent a command, for the audit trail."""

    USER = "user"  # a person through the API or the pages
    TOKEN = "token"  # an API client authenticated by token
    MISSION = "mission"  # a mission script through the fleet client
    GROUND = "ground"  # the ground station itself (critical-battery return)


@dataclass(frozen=True, slots=True)
class CommandSource:
    """The sender of a command: ``name`` is the user name, token name, mission id or component."""

    kind: SourceKind
    name: str
    mission_id: str | None = None

    def __post_init__(self) -> None:
        if (self.kind is SourceKind.MISSION) != (self.mission_id is not None):
            raise ValueError("a mission_id is given exactly when the source is a mission")

    @classmethod
    def mission(cls, mission_id: str) -> CommandSource:
        return cls(SourceKind.MISSION, mission_id, mission_id)

    def __str__(self) -> str:
        return f"{self.kind} {self.name}"


GROUND_SOURCE = CommandSource(SourceKind.GROUND, "status updater")


class MissionEndCause(StrEnum):
    """Why the ground asks for a mission to end; the values are mission causes of the same names
    (``missions/engine/causes.py``), and docs/reference.md says when each is raised. ``sensor`` is
    a :class:`SensorLost` of a mission's drone: the mission side ends the mission only if it relies
    on that drone's sensors."""

    DRONE_ERROR = "drone_error"
    MANUAL = "manual"
    TIMEOUT = "timeout"
    CMD_EXEC = "cmd_exec"
    RETURN = "return"
    LINK_LOSS = "link_loss"
    SENSOR = "sensor"


@dataclass(frozen=True, slots=True)
class Registered:
    drone_id: str
    at_ms: int


@dataclass(frozen=True, slots=True)
class Reconnected:
    drone_id: str
    at_ms: int
    silent_ms: int


@dataclass(frozen=True, slots=True)
class StateChanged:
    drone_id: str
    at_ms: int
    old: DroneState
    new: DroneState


@dataclass(frozen=True, slots=True)
class CommandUpdate:
    """A status about one command; ``terminal`` once the command will report nothing more.
    ``params`` are the command's parameters as far as the ground knows them (those it sent, and
    the target a starting goto or move reports): where the command flies, for the map."""

    drone_id: str
    at_ms: int
    cmd: str
    cmd_id: str | None
    state: str
    description: str
    reason: str | None
    terminal: bool
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class CommandSent:
    drone_id: str
    at_ms: int
    cmd: str
    cmd_id: str | None
    description: str
    source: CommandSource


@dataclass(frozen=True, slots=True)
class SensorAttached:
    drone_id: str
    at_ms: int
    sensor_type: str


@dataclass(frozen=True, slots=True)
class SensorLost:
    """A sensor timed out; a mission relying on it may have to end (the mission side decides)."""

    drone_id: str
    at_ms: int
    sensor_type: str
    mission_id: str | None


@dataclass(frozen=True, slots=True)
class MissionChanged:
    drone_id: str
    at_ms: int
    old: str | None
    new: str | None


@dataclass(frozen=True, slots=True)
class LogLine:
    """One line of the drone event log (docs/reference.md); ``source`` for commands sent."""

    drone_id: str
    at_ms: int
    level: LogLevel
    text: str
    source: CommandSource | None = None


@dataclass(frozen=True, slots=True)
class MissionEndRequested:
    """The hook of the mission side: end ``mission_id`` because of its drone."""

    drone_id: str
    at_ms: int
    mission_id: str
    cause: MissionEndCause
    detail: str


@dataclass(frozen=True, slots=True)
class CriticalBatteryReturn:
    """Send ``drone_id`` home: critical battery during a mission and the setting says so."""

    drone_id: str
    at_ms: int
    mission_id: str
    battery: float


@dataclass(frozen=True, slots=True)
class DroneForgotten:
    """An admin removed the drone from the ground station; its next message registers it anew."""

    drone_id: str
    at_ms: int
    source: CommandSource


@dataclass(frozen=True, slots=True)
class LiveStateRebuilt:
    """Redis had lost the live state (restarted empty) and the bridge wrote it again: whoever
    read the fleet from Redis meanwhile (a websocket snapshot) should read it again."""

    at_ms: int
    drones: int


Event = (
    Registered
    | Reconnected
    | StateChanged
    | CommandUpdate
    | CommandSent
    | SensorAttached
    | SensorLost
    | MissionChanged
    | LogLine
    | MissionEndRequested
    | CriticalBatteryReturn
    | DroneForgotten
    | LiveStateRebuilt
)


def event_to_dict(event: Event) -> dict[str, Any]:
    """JSON-ready form for Redis and the websocket: ``{"event": "StateChanged", ...fields}``."""
    body: dict[str, Any] = {"event": type(event).__name__}
    for name in event.__slots__:
        value = getattr(event, name)
        body[name] = (
            value
            if not isinstance(value, CommandSource)
            else {
                "kind": str(value.kind),
                "name": value.name,
                "missionId": value.mission_id,
            }
        )
    return body
