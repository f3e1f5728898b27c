"""Telemetry messages (docs/messages.md, topic ``/telem``) built from a :class:`VehicleState`.

Only the fields the ground uses leave the drone; health checks are grouped into the ``healthFail``
list (empty when all pass) and the velocity is reduced to its norm, ``speed``.
"""

from __future__ import annotations

from typing import Any

from agent.mavlink.vehicle import GlobalPosition, VehicleState
from agent.protocol import now_ms


def _position(pos: GlobalPosition) -> dict[str, float]:
    return {"lat": pos.lat_deg, "lon": pos.lon_deg, "alt": pos.alt_amsl_m}


def _clamp(value: float | None, low: float, high: float | None) -> float | None:
    """Keep a flight controller's rounding (101 %, -0.0 V) inside the schema's bounds."""
    if value is None:
        return None
    value = max(low, value)
    return value if high is None else min(high, value)


def build_telemetry(
    drone_id: str, state: VehicleState, timestamp_ms: int | None = None
) -> dict[str, Any] | None:
    """The telemetry message, or None while there is nothing truthful to send (no flight
    controller, or no position yet: the schema has no "unknown position", and a made-up one would
    put the drone on the map where it is not)."""
    if not state.connected or state.position is None:
        return None
    return {
        "droneId": drone_id,
        "timestamp": now_ms() if timestamp_ms is None else timestamp_ms,
        "armed": state.armed,
        "battery": {
            "remaining_percent": _clamp(state.battery_remaining, 0.0, 1.0),
            "voltage": _clamp(state.battery_voltage_v, 0.0, None),
        },
        "flight_mode": state.flight_mode,
        "gpsInfo": {"fixType": state.gps_fix, "satellites": state.satellites},
        "heading": state.heading_deg,
        "healthFail": list(state.health_failures),
        "home": None if state.home is None else _position(state.home),
        "landed_state": state.landed_state,
        "position": {**_position(state.position), "relative_alt": state.relative_alt_m},
        "speed": state.speed_mps,
    }
