"""The drone record the ground keeps and the rule deriving its state
(docs/reference.md, drone states).

A :class:`Drone` combines the latest telemetry, kept as the drone sent it, with what the status
messages told: the command it executes, errors, warnings, attached sensors, the mission it works for.
It is plain data: the status updater changes it, the bridge stores it (``to_record``) in Redis, the
REST layer reads it back (``from_record``) to answer ``GET /api/drones`` and to admit commands.
Times named ``*_ms`` are the ground's clock unless they say ``timestamp`` (the drone's clock).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class DroneState(StrEnum):
    """The drone states of docs/reference.md, as ``derive_state`` computes them."""

    UNKNOWN = "unknown"
    ERROR = "error"
    MANUAL = "manual"
    ACTIVE = "active"
    HOLD = "hold"
    READY = "ready"


class ErrorCode(StrEnum):
    """Errors that stop a drone from being used (state ``error``)."""

    CRITICAL_BATTERY = "critical_battery"
    HEALTH_CHECK_FAILED = "health_check_failed"


class WarningCode(StrEnum):
    """Conditions the operator is told about that do not stop the drone."""

    LOW_BATTERY = "low_battery"
    FLIGHT_CONTROLLER_DISCONNECTED = "flight_controller_disconnected"


class BatteryLevel(StrEnum):
    """Where the battery stands against the two thresholds (``battery_low``, ``battery_critical``)."""

    OK = "ok"
    LOW = "low"
    CRITICAL = "critical"


#: Flight modes in which the autopilot flies a task of its own: the drone is busy even when the
#: ground does not know the command (it restarted, or the drone started an automatic return).
BUSY_FLIGHT_MODES = frozenset({"takeoff", "land", "return_to_launch", "mission"})
BUSY_LANDED_STATES = frozenset({"taking_off", "landing"})
#: States in which the drone cannot be commanded nor assigned.
UNAVAILABLE_STATES = frozenset({DroneState.UNKNOWN, DroneState.ERROR, DroneState.MANUAL})


@dataclass
class CommandRecord:
    """A command the drone reported as started or queued (``currentCommand`` of ``info``)."""

    cmd: str
    cmd_id: str | None
    state: str  # "start" or "queued"
    description: str
    params: dict[str, Any]
    since_ms: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "cmd": self.cmd,
            "cmdId": self.cmd_id,
            "state": self.state,
            "description": self.description,
            "params": dict(self.params),
            "timestamp": self.since_ms,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CommandRecord:
        return cls(
            cmd=data["cmd"],
            cmd_id=data.get("cmdId"),
            state=data["state"],
            description=data["description"],
            params=dict(data.get("params", {})),
            since_ms=data["timestamp"],
        )


@dataclass
class SensorReading:
    """The latest reading of one sensor type attached to the drone."""

    type: str
    value: Any
    timestamp: int  # the sensor's clock, as sent
    last_seen_ms: int  # the ground's clock, for the sensor timeout

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.type,
            "value": self.value,
            "timestamp": self.timestamp,
            "lastSeen": self.last_seen_ms,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SensorReading:
        return cls(data["type"], data["value"], data["timestamp"], data["lastSeen"])


@dataclass
class Drone:
    """Everything the ground knows about one drone."""

    drone_id: str
    registered_ms: int
    #: Last telemetry or status from the drone's agent (ground clock); None if only sensors spoke.
    #: Sensor messages do not count: a sensor node can outlive a crashed agent.
    last_message_ms: int | None = None
    telemetry: dict[str, Any] | None = None
    state: DroneState = DroneState.UNKNOWN
    timed_out: bool = False
    manual: bool = False
    current_command: CommandRecord | None = None
    #: A goto waiting for the takeoff to finish (the agent keeps only the last one).
    queued_command: CommandRecord | None = None
    errors: list[ErrorCode] = field(default_factory=list)
    warnings: list[WarningCode] = field(default_factory=list)
    battery_level: BatteryLevel = BatteryLevel.OK
    sensors: dict[str, SensorReading] = field(default_factory=dict)
    mission_id: str | None = None
    #: Whether the mission side was already asked to end ``mission_id`` (asked once per assignment).
    mission_end_requested: bool = False
    #: Bumped on every change of the non-telemetry data, so the bridge rewrites ``info`` only then.
    revision: int = 0

    @property
    def assignable(self) -> bool:
        """Free for a mission: not on one, and commandable. An active drone is assignable: a
        mission may take a drone busy with an operator's command."""
        return self.mission_id is None and self.state not in UNAVAILABLE_STATES

    def add_error(self, code: ErrorCode) -> bool:
        if code in self.errors:
            return False
        self.errors.append(code)
        return True

    def remove_error(self, code: ErrorCode) -> bool:
        if code not in self.errors:
            return False
        self.errors.remove(code)
        return True

    def add_warning(self, code: WarningCode) -> bool:
        if code in self.warnings:
            return False
        self.warnings.append(code)
        return True

    def remove_warning(self, code: WarningCode) -> bool:
        if code not in self.warnings:
            return False
        self.warnings.remove(code)
        return True

    def info(self) -> dict[str, Any]:
        """The ``info`` object of ``GET /api/drones/{id}`` (timestamps in ms, alerts as codes)."""
        command = self.current_command
        return {
            "droneId": self.drone_id,
            "state": str(self.state),
            "currentCommand": None
            if command is None
            else {
                "cmd": command.cmd,
                "cmdId": command.cmd_id,
                "description": command.description,
                "timestamp": command.since_ms,
            },
            "queuedCommand": None if self.queued_command is None else self.queued_command.description,
            "sensors": sorted(self.sensors),
            "assignableToMission": self.assignable,
            "mission": self.mission_id,
            "errors": [str(e) for e in self.errors],
            "warns": [str(w) for w in self.warnings],
            "lastMessage": self.last_message_ms,
        }

    def sensor_data(self) -> list[dict[str, Any]]:
        """The ``sensors`` list of ``GET /api/drones/{id}``: the latest reading of each type."""
        return [
            {"type": r.type, "timestamp": r.timestamp, "value": r.value}
            for r in sorted(self.sensors.values(), key=lambda r: r.type)
        ]

    def to_record(self) -> dict[str, Any]:
        """Everything but the telemetry, JSON-ready: the bridge stores the latest telemetry under a
        key of its own, written on every message, and the record only when the rest changes, so a
        copy in the record would be stale and would double what a new websocket client reads.
        :meth:`from_record` takes the telemetry as the record's ``telem``, where the readers of
        the two keys put it."""
        return {
            "droneId": self.drone_id,
            "registered": self.registered_ms,
            "lastMessage": self.last_message_ms,
            "state": str(self.state),
            "timedOut": self.timed_out,
            "manual": self.manual,
            "currentCommand": None if self.current_command is None else self.current_command.to_dict(),
            "queuedCommand": None if self.queued_command is None else self.queued_command.to_dict(),
            "errors": [str(e) for e in self.errors],
            "warns": [str(w) for w in self.warnings],
            "battery": str(self.battery_level),
            "sensors": [r.to_dict() for r in self.sensors.values()],
            "mission": self.mission_id,
            "missionEndRequested": self.mission_end_requested,
            "revision": self.revision,
        }

    @classmethod
    def from_record(cls, data: Mapping[str, Any]) -> Drone:
        current, queued = data.get("currentCommand"), data.get("queuedCommand")
        return cls(
            drone_id=data["droneId"],
            registered_ms=data["registered"],
            last_message_ms=data.get("lastMessage"),
            telemetry=data.get("telem"),
            state=DroneState(data["state"]),
            timed_out=data.get("timedOut", False),
            manual=data.get("manual", False),
            current_command=None if current is None else CommandRecord.from_dict(current),
            queued_command=None if queued is None else CommandRecord.from_dict(queued),
            errors=[ErrorCode(e) for e in data.get("errors", [])],
            warnings=[WarningCode(w) for w in data.get("warns", [])],
            battery_level=BatteryLevel(data.get("battery", "ok")),
            sensors={r["type"]: SensorReading.from_dict(r) for r in data.get("sensors", [])},
            mission_id=data.get("mission"),
            mission_end_requested=data.get("missionEndRequested", False),
            revision=data.get("revision", 0),
        )


def is_airborne(telemetry: Mapping[str, Any] | None) -> bool:
    """Off the ground, or possibly so: a landed state the autopilot does not know counts as
    airborne while armed, because treating a flying drone as landed is the worse mistake."""
    if telemetry is None:
        return False
    landed = telemetry.get("landed_state")
    if landed == "unknown":
        return bool(telemetry.get("armed"))
    return landed in ("in_air", "taking_off", "landing")


def derive_state(drone: Drone) -> DroneState:
    """The drone state (docs/reference.md), from the record. Rules in order, the first that holds wins:

    1. ``unknown`` — the drone timed out (no telemetry or status for ``drone_timeout_ms``), or
       no telemetry has arrived yet (registered by a status or sensor message): the ground cannot
       tell what it is doing.
    2. ``error`` — the drone has errors (critical battery, failed health check). Error outranks
       manual: a pilot flying a drone with a failing sensor must see the failure first.
    3. ``manual`` — the agent reported ``start_manual`` and not yet ``stop_manual``.
       The flight mode alone is not used: autopilots sit in "manual-like" modes (PX4 posctl,
       ArduPilot stabilize) on the ground with nobody at the sticks, and that would reject every
       command. The status messages decide, and the agent owns them.
    4. ``active`` — the drone executes a command: one reported started (or queued) and not yet
       finished, cancelled, stopped or failed; or the autopilot flies a task of its own (flight
       mode takeoff, land, return_to_launch, mission; landed state taking_off or landing), which
       covers automatic returns and a ground restarted mid-command. The flight mode counts only
       while armed: PX4 and ArduPilot stay in land / return_to_launch after landing and disarming,
       and a disarmed drone on the ground executes nothing.
    5. ``hold`` — airborne with nothing to do: "hovering on air" (see :func:`is_airborne`).
    6. ``ready`` — on the ground, armed or not, "landed and ready to be commanded".
    """
    telemetry = drone.telemetry
    if drone.timed_out or telemetry is None:
        return DroneState.UNKNOWN
    if drone.errors:
        return DroneState.ERROR
    if drone.manual:
        return DroneState.MANUAL
    if (
        drone.current_command is not None
        or drone.queued_command is not None
        or (telemetry.get("armed") and telemetry.get("flight_mode") in BUSY_FLIGHT_MODES)
        or telemetry.get("landed_state") in BUSY_LANDED_STATES
    ):
        return DroneState.ACTIVE
    if is_airborne(telemetry):
        return DroneState.HOLD
    return DroneState.READY


def filter_drones(
    drones: Iterable[Drone], *, states: Iterable[str] = (), sensors: Iterable[str] = ()
) -> list[Drone]:
    """``GET /api/drones`` filters: any of ``states``, and all of ``sensors``."""
    wanted_states, wanted_sensors = set(states), set(sensors)
    return [
        d
        for d in drones
        if (not wanted_states or d.state in wanted_states) and wanted_sensors.issubset(d.sensors)
    ]
