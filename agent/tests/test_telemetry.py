"""Telemetry messages (docs/messages.md) validate against the wire schema."""

from __future__ import annotations

import math

import pytest

from agent.mavlink.vehicle import GlobalPosition, VehicleState
from agent.protocol import ProtocolError, validate
from agent.telemetry import build_telemetry

HOME = GlobalPosition(47.3979674, 8.5431335, 487.998)


def _state(**changes: object) -> VehicleState:
    base = {
        "connected": True,
        "armed": True,
        "flight_mode": "hold",
        "landed_state": "in_air",
        "position": GlobalPosition(47.3980, 8.5432, 497.9),
        "relative_alt_m": 9.9,
        "velocity_ned_mps": (3.0, 4.0, 0.0),
        "heading_deg": 359.7,
        "home": HOME,
        "battery_remaining": 0.98,
        "battery_voltage_v": 12.15,
        "gps_fix": "fix_dgps",
        "satellites": 16,
        "health_failures": ("accelerometer",),
    }
    base.update(changes)
    return VehicleState(**base)  # type: ignore[arg-type]


def test_it_builds_a_valid_example_19_message() -> None:
    message = build_telemetry("drone01", _state(), timestamp_ms=1586998439212)
    assert message is not None
    validate("telemetry", message)
    assert message["speed"] == pytest.approx(5.0)
    assert message["healthFail"] == ["accelerometer"]
    assert message["gpsInfo"] == {"fixType": "fix_dgps", "satellites": 16}
    assert message["home"] == {"lat": HOME.lat_deg, "lon": HOME.lon_deg, "alt": HOME.alt_amsl_m}
    assert message["position"]["relative_alt"] == 9.9
    assert message["timestamp"] == 1586998439212


def test_unknown_home_and_battery_are_null_and_still_valid() -> None:
    message = build_telemetry("drone01", _state(home=None, battery_remaining=None, battery_voltage_v=None))
    assert message is not None
    validate("telemetry", message)
    assert message["home"] is None
    assert message["battery"] == {"remaining_percent": None, "voltage": None}


def test_an_out_of_range_battery_is_clamped_into_the_schema() -> None:
    message = build_telemetry("drone01", _state(battery_remaining=1.01))
    assert message is not None
    assert message["battery"]["remaining_percent"] == 1.0
    validate("telemetry", message)


def test_no_telemetry_without_a_position_or_a_flight_controller() -> None:
    assert build_telemetry("drone01", _state(position=None)) is None
    assert build_telemetry("drone01", _state(connected=False)) is None


def test_the_schema_would_reject_a_nan_speed_so_the_message_never_carries_one() -> None:
    message = build_telemetry("drone01", _state())
    assert message is not None
    assert math.isfinite(message["speed"])
    with pytest.raises(ProtocolError):
        validate("telemetry", {**message, "flight_mode": "flying"})
