"""Typed commands: what a schema-valid command message asks for, with its units explicit.

:func:`parse_command` is the only place that reads command dicts; past it every distance, angle and
speed lives in an attribute whose name carries its unit, and the configuration's defaults (takeoff
altitude, return altitude, maximum speed) are already filled in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agent.config import AgentConfig
from agent.mavlink.driver import Setpoint


@dataclass(frozen=True)
class Command:
    """Base of every command: its wire name and the optional ``cmdId`` every status echoes."""

    name: str
    cmd_id: str | None


@dataclass(frozen=True)
class Arm(Command):
    pass


@dataclass(frozen=True)
class Disarm(Command):
    pass


@dataclass(frozen=True)
class Takeoff(Command):
    relative_alt_m: float


@dataclass(frozen=True)
class Land(Command):
    pass


@dataclass(frozen=True)
class Return(Command):
    """Climb to at least ``min_relative_alt_m`` above home, fly home and land."""

    min_relative_alt_m: float


@dataclass(frozen=True)
class Goto(Command):
    """Fly to a position and hold there.

    ``alt_amsl_m`` None keeps the current altitude; ``face_target`` (``yaw: null`` on the wire)
    turns towards the target; otherwise ``yaw_deg`` None keeps the current heading. ``speed_mps`` is
    the configured ``maxSpeed`` unless the command gave one.
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float | None
    yaw_deg: float | None
    face_target: bool
    speed_mps: float


@dataclass(frozen=True)
class Move(Command):
    """Move relative to the current position and heading: right, forward, up."""

    right_m: float
    forward_m: float
    up_m: float
    speed_mps: float


@dataclass(frozen=True)
class Turn(Command):
    """Rotate by ``by_deg`` (clockwise positive) from the current heading."""

    by_deg: float


@dataclass(frozen=True)
class Cancel(Command):
    pass


@dataclass(frozen=True)
class StartOffboard(Command):
    pass


@dataclass(frozen=True)
class StopOffboard(Command):
    pass


@dataclass(frozen=True)
class OffboardSetpoint(Command):
    """position_ned, velocity_ned, velocity_body, attitude or attitude_rate."""

    setpoint: Setpoint


#: Wire parameter → Setpoint field, per offboard command (units as docs/messages.md).
_SETPOINT_FIELDS: dict[str, dict[str, str]] = {
    "position_ned": {"north": "north_m", "east": "east_m", "down": "down_m", "yaw": "yaw_deg"},
    "velocity_ned": {"north": "north_mps", "east": "east_mps", "down": "down_mps", "yaw": "yaw_deg"},
    "velocity_body": {
        "forward": "forward_mps",
        "right": "right_mps",
        "down": "down_mps",
        "yaw": "yaw_rate_dps",
    },
    "attitude": {"roll": "roll_deg", "pitch": "pitch_deg", "yaw": "yaw_deg", "thrust": "thrust"},
    "attitude_rate": {
        "roll": "roll_rate_dps",
        "pitch": "pitch_rate_dps",
        "yaw": "yaw_rate_dps",
        "thrust": "thrust",
    },
}

#: Offboard commands that have an end condition: they are "cancelled"/"finished", the others
#: are only ever "stopped" (docs/reference.md).
OFFBOARD_WITH_TARGET = ("position_ned",)


def _float(obj: dict[str, Any], key: str) -> float | None:
    value = obj.get(key)
    return None if value is None else float(value)


def parse_command(obj: dict[str, Any], config: AgentConfig) -> Command:
    """Turn a command that passed :func:`agent.protocol.validate_command` into a typed command."""
    name = obj["cmd"]
    cmd_id = obj.get("cmdId")
    simple = {
        "arm": Arm,
        "disarm": Disarm,
        "land": Land,
        "cancel": Cancel,
        "start_offboard": StartOffboard,
        "stop_offboard": StopOffboard,
    }
    if name in simple:
        return simple[name](name, cmd_id)
    if name == "takeoff":
        return Takeoff(name, cmd_id, float(obj.get("alt", config.takeoff_altitude_m)))
    if name == "return":
        return Return(name, cmd_id, float(obj.get("alt", config.return_altitude_m)))
    if name == "goto":
        yaw_given = "yaw" in obj
        return Goto(
            name,
            cmd_id,
            lat_deg=float(obj["lat"]),
            lon_deg=float(obj["lon"]),
            alt_amsl_m=_float(obj, "alt"),
            yaw_deg=_float(obj, "yaw"),
            face_target=yaw_given and obj["yaw"] is None,
            speed_mps=float(obj.get("speed", config.max_speed_mps)),
        )
    if name == "move":
        return Move(
            name,
            cmd_id,
            right_m=float(obj.get("x", 0.0)),
            forward_m=float(obj.get("y", 0.0)),
            up_m=float(obj.get("z", 0.0)),
            speed_mps=float(obj.get("speed", config.max_speed_mps)),
        )
    if name == "turn":
        return Turn(name, cmd_id, float(obj["deg"]))
    if name in _SETPOINT_FIELDS:
        fields = {attr: _float(obj, key) for key, attr in _SETPOINT_FIELDS[name].items()}
        return OffboardSetpoint(name, cmd_id, Setpoint(kind=name, **fields))
    raise ValueError(f"no parser for command {name!r}")  # unreachable after validate_command
