"""JSON Schemas of the messages exchanged between the drones and the ground (docs/messages.md).

This module is the single definition of the wire format: the agent validates the commands it
receives with it and the ground validates API input and bridge traffic with it. Every message is a
``std_msgs/String`` carrying one JSON object with ``droneId`` and ``timestamp`` (ms since the epoch).
Units are in the field tables of ``docs/messages.md``; they never change between commands.
"""

from __future__ import annotations

from typing import Any

#: Largest JSON payload accepted on any topic, in bytes; larger messages are dropped and counted.
MAX_MESSAGE_BYTES = 64 * 1024
#: Deepest nesting of arrays and objects accepted (the message object itself is level 1). The
#: deepest message of the protocol has 3 levels; a sensor's ``value`` may nest, but not without end:
#: thousands of nested arrays fit in 64 KiB and would exhaust a recursive reader's stack.
MAX_NESTING_DEPTH = 32

#: ``(?![\s\S])`` instead of ``$``: Python's ``$`` also matches before a trailing newline, so
#: "drone01\n" would pass; the lookahead means "end of string" in both ECMA and Python regexes.
DRONE_ID_CHARS = r"[A-Za-z0-9_.-]{1,64}"
DRONE_ID_PATTERN = rf"^{DRONE_ID_CHARS}(?![\s\S])"

ACTION_COMMANDS = ("arm", "disarm", "takeoff", "land", "goto", "return")
OFFBOARD_COMMANDS = (
    "start_offboard",
    "stop_offboard",
    "position_ned",
    "velocity_ned",
    "velocity_body",
    "attitude",
    "attitude_rate",
)
CUSTOM_COMMANDS = ("cancel", "turn", "move")
#: Which ``mode`` each command belongs to.
COMMAND_MODES: dict[str, str] = {
    **{c: "action" for c in ACTION_COMMANDS},
    **{c: "offboard" for c in OFFBOARD_COMMANDS},
    **{c: "custom" for c in CUSTOM_COMMANDS},
}

#: Command states (docs/messages.md, topic ``/status``).
COMMAND_STATES = ("start", "stop", "cancel", "finish", "queued", "success", "failure")
#: System states: what happened without a command; ``link_loss``: the ground fell silent and the agent acted.
SYSTEM_STATES = (
    "connect",
    "disconnect",
    "disarm",
    "return",
    "stop_offboard",
    "start_manual",
    "stop_manual",
    "link_loss",
)
LINK_LOSS_ACTIONS = ("hold", "return", "land")

FLIGHT_MODES = (
    "unknown", "ready", "takeoff", "hold", "mission", "return_to_launch", "land", "offboard",
    "follow_me", "manual", "altctl", "posctl", "acro", "stabilized", "rattitude",
)  # fmt: skip
FIX_TYPES = ("no_gps", "no_fix", "fix_2d", "fix_3d", "fix_dgps", "rtk_float", "rtk_fixed")
HEALTH_FAILURES = (
    "gyrometer", "accelerometer", "magnetometer", "level", "levelPos", "globalPos", "homePos",
)  # fmt: skip
LANDED_STATES = ("unknown", "on_ground", "in_air", "taking_off", "landing")


def _number(minimum: float, maximum: float) -> dict[str, Any]:
    return {"type": "number", "minimum": minimum, "maximum": maximum}


LATITUDE = _number(-90, 90)
LONGITUDE = _number(-180, 180)
#: Altitude above mean sea level: from below the Dead Sea shore to well above any drone ceiling.
ALTITUDE_AMSL = _number(-500, 10_000)
#: Altitude relative to home or ground: never negative, never absurd.
ALTITUDE_RELATIVE = {"type": "number", "exclusiveMinimum": 0, "maximum": 1_000}
ANGLE = _number(-360, 360)
ANGULAR_RATE = _number(-720, 720)
SPEED = {"type": "number", "exclusiveMinimum": 0, "maximum": 50}
VELOCITY = _number(-50, 50)
OFFSET = _number(-10_000, 10_000)
THRUST = _number(0, 1)

BASE_PROPERTIES: dict[str, Any] = {
    "droneId": {"type": "string", "pattern": DRONE_ID_PATTERN},
    "timestamp": {"type": "integer", "minimum": 0},
}
CMD_ID: dict[str, Any] = {"type": "string", "minLength": 1, "maxLength": 64}

#: Parameters of every command: the only keys allowed besides the common ones, so a misspelt
#: parameter ("altitude" for "alt") is an error instead of a silent default.
COMMAND_PARAMETERS: dict[str, dict[str, Any]] = {
    "arm": {},
    "disarm": {},
    "takeoff": {"alt": ALTITUDE_RELATIVE},
    "land": {},
    "goto": {
        "lat": LATITUDE,
        "lon": LONGITUDE,
        "alt": ALTITUDE_AMSL,
        "yaw": {"anyOf": [ANGLE, {"type": "null"}]},
        "speed": SPEED,
    },
    "return": {"alt": {"type": "number", "minimum": 0, "maximum": 1_000}},
    "start_offboard": {},
    "stop_offboard": {},
    "position_ned": {"north": OFFSET, "east": OFFSET, "down": OFFSET, "yaw": ANGLE},
    "velocity_ned": {"north": VELOCITY, "east": VELOCITY, "down": VELOCITY, "yaw": ANGLE},
    "velocity_body": {"forward": VELOCITY, "right": VELOCITY, "down": VELOCITY, "yaw": ANGULAR_RATE},
    "attitude": {"roll": _number(-90, 90), "pitch": _number(-90, 90), "yaw": ANGLE, "thrust": THRUST},
    "attitude_rate": {
        "roll": ANGULAR_RATE,
        "pitch": ANGULAR_RATE,
        "yaw": ANGULAR_RATE,
        "thrust": THRUST,
    },
    "cancel": {},
    "turn": {"deg": _number(-3600, 3600)},
    "move": {"x": OFFSET, "y": OFFSET, "z": OFFSET, "speed": SPEED},
}
REQUIRED_PARAMETERS: dict[str, tuple[str, ...]] = {"goto": ("lat", "lon"), "turn": ("deg",)}


def command_schema(cmd: str) -> dict[str, Any]:
    """The full schema of one command, common keys included (no ``droneId``/``timestamp`` needed
    when ``for_api`` is used by the ground: see :func:`command_body_schema`)."""
    schema = command_body_schema(cmd)
    schema["properties"] = {**BASE_PROPERTIES, **schema["properties"]}
    schema["required"] = ["droneId", "timestamp", *schema["required"]]
    return schema


def command_body_schema(cmd: str) -> dict[str, Any]:
    """Schema of a command as a client writes it, without ``droneId`` and ``timestamp``."""
    return {
        "type": "object",
        "properties": {
            "mode": {"const": COMMAND_MODES[cmd]},
            "cmd": {"const": cmd},
            "cmdId": CMD_ID,
            **COMMAND_PARAMETERS[cmd],
        },
        "required": ["mode", "cmd", *REQUIRED_PARAMETERS.get(cmd, ())],
        "additionalProperties": False,
    }


#: Envelope checked before the per-command schema, so that an unknown command gets one clear error.
COMMAND_ENVELOPE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        **BASE_PROPERTIES,
        "mode": {"enum": ["action", "offboard", "custom"]},
        "cmd": {"enum": list(COMMAND_MODES)},
        "cmdId": CMD_ID,
    },
    "required": ["droneId", "timestamp", "mode", "cmd"],
}

_POSITION: dict[str, Any] = {
    "type": "object",
    "properties": {"lat": LATITUDE, "lon": LONGITUDE, "alt": {"type": "number"}},
    "required": ["lat", "lon", "alt"],
}

TELEMETRY_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        **BASE_PROPERTIES,
        "armed": {"type": "boolean"},
        "battery": {
            "type": "object",
            "properties": {
                "remaining_percent": {"type": ["number", "null"], "minimum": 0, "maximum": 1},
                "voltage": {"type": ["number", "null"], "minimum": 0},
            },
            "required": ["remaining_percent", "voltage"],
        },
        "flight_mode": {"enum": list(FLIGHT_MODES)},
        "gpsInfo": {
            "type": "object",
            "properties": {
                "fixType": {"enum": list(FIX_TYPES)},
                "satellites": {"type": "integer", "minimum": 0},
            },
            "required": ["fixType", "satellites"],
        },
        "heading": {"type": "number"},
        "healthFail": {"type": "array", "items": {"enum": list(HEALTH_FAILURES)}},
        # Home is null until the flight controller reports one.
        "home": {"anyOf": [_POSITION, {"type": "null"}]},
        "landed_state": {"enum": list(LANDED_STATES)},
        # position.alt is AMSL (as goto's alt); position.relative_alt is above home.
        "position": {
            **_POSITION,
            "properties": {**_POSITION["properties"], "relative_alt": {"type": "number"}},
        },
        "speed": {"type": "number", "minimum": 0},
    },
    "required": [
        "droneId", "timestamp", "armed", "battery", "flight_mode", "gpsInfo", "heading",
        "healthFail", "home", "landed_state", "position", "speed",
    ],
}  # fmt: skip

STATUS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        **BASE_PROPERTIES,
        "cmdId": CMD_ID,
        # Any bounded name, not only known commands: a failure must be able to answer an unknown one.
        "command": {"type": "string", "minLength": 1, "maxLength": 64},
        "component": {"type": "string", "minLength": 1},
        "state": {"type": "string"},
        "reason": {"type": "string"},
        # A refusal's explanation for people when ``reason`` is a code (``expired``, ``clock_skew``).
        "detail": {"type": "string"},
        "coords": _POSITION,
        "altitude": {"type": "number"},
        "action": {"enum": list(LINK_LOSS_ACTIONS)},
    },
    "required": ["droneId", "timestamp", "state"],
    "oneOf": [
        {"required": ["command"], "properties": {"state": {"enum": list(COMMAND_STATES)}}},
        {"required": ["component"], "properties": {"state": {"enum": list(SYSTEM_STATES)}}},
    ],
}

SENSOR_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        **BASE_PROPERTIES,
        "type": {"type": "string", "pattern": r"^[a-z][a-z0-9_]{0,31}$"},
        "value": {},
    },
    "required": ["droneId", "timestamp", "type", "value"],
}

#: What the ground publishes on the heartbeat topic so agents can tell the link is alive.
HEARTBEAT_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"source": {"type": "string"}, "timestamp": BASE_PROPERTIES["timestamp"]},
    "required": ["source", "timestamp"],
}

MESSAGE_SCHEMAS: dict[str, dict[str, Any]] = {
    "telemetry": TELEMETRY_SCHEMA,
    "status": STATUS_SCHEMA,
    "sensor": SENSOR_SCHEMA,
    "heartbeat": HEARTBEAT_SCHEMA,
}
