"""Build MAVLink 2 bytes as an autopilot would send them, and decode them as the agent does."""

from __future__ import annotations

from typing import Any

from agent.mavlink.connection import mavutil

mavlink = mavutil.mavlink


def autopilot_encoder(system_id: int = 1, component_id: int = 1) -> Any:
    """A pymavlink encoder that signs messages as the flight controller."""
    return mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)


def to_bytes(encoder: Any, *messages: Any) -> bytes:
    return b"".join(m.pack(encoder) for m in messages)


def decode_bytes(data: bytes) -> list[Any]:
    """The messages in ``data``, parsed by a fresh receiver."""
    parser = mavlink.MAVLink(None)
    return parser.parse_buffer(data) or []


def roundtrip(*messages: Any, system_id: int = 1) -> list[Any]:
    """Messages as the agent receives them: packed to wire bytes and parsed back."""
    return decode_bytes(to_bytes(autopilot_encoder(system_id), *messages))
