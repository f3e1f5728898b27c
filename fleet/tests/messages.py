"""Wire messages as a drone sends them, stamped with the real clock (the bridge checks skew)."""

from __future__ import annotations

import copy
from typing import Any

from agent.protocol import codec

#: Landed, healthy, 3D fix.
TELEMETRY: dict[str, Any] = {
    "droneId": "drone01",
    "timestamp": 0,
    "armed": False,
    "battery": {"remaining_percent": 0.98, "voltage": 12.15},
    "flight_mode": "hold",
    "gpsInfo": {"fixType": "fix_3d", "satellites": 10},
    "heading": -0.29,
    "healthFail": [],
    "home": {"lat": 40.63349, "lon": -8.6608147, "alt": 8.196},
    "landed_state": "on_ground",
    "position": {"lat": 40.6334901, "lon": -8.660815, "alt": 8.2, "relative_alt": 0.0},
    "speed": 0.0,
}


def telemetry(drone_id: str, **overrides: Any) -> dict[str, Any]:
    msg = copy.deepcopy(TELEMETRY)
    msg.update({"droneId": drone_id, "timestamp": codec.now_ms(), **overrides})
    return msg


def status(drone_id: str, **fields: Any) -> dict[str, Any]:
    return {"droneId": drone_id, "timestamp": codec.now_ms(), **fields}


def sensor(drone_id: str, sensor_type: str, value: Any) -> dict[str, Any]:
    return {"droneId": drone_id, "timestamp": codec.now_ms(), "type": sensor_type, "value": value}
