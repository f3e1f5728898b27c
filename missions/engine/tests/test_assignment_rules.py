"""Assignment rules as pure logic: priority order, the pre-flight check, and ties."""

from __future__ import annotations

from typing import Any

import pytest

from fleet.client import DroneView
from fleet.domain.drone import Drone, DroneState, ErrorCode, SensorReading
from missions.engine.assignment import Requirement, preflight, priority_order, rank
from missions.engine.errors import MissionAbort

NOW = 1_700_000_000_000


def view(
    drone_id: str,
    *,
    battery: float = 0.9,
    sensors: tuple[str, ...] = (),
    lat: float = 40.0,
    lon: float = -8.0,
    fix: str = "fix_3d",
    health: tuple[str, ...] = (),
    state: DroneState = DroneState.READY,
    mission: str | None = None,
    last_ms: int = NOW,
) -> DroneView:
    telemetry: dict[str, Any] = {
        "armed": False,
        "battery": {"remaining_percent": battery, "voltage": 12.0},
        "gpsInfo": {"fixType": fix, "satellites": 10},
        "healthFail": list(health),
        "position": {"lat": lat, "lon": lon, "alt": 10.0, "relative_alt": 0.0},
        "landed_state": "on_ground",
    }
    drone = Drone(
        drone_id,
        registered_ms=NOW - 60_000,
        last_message_ms=last_ms,
        telemetry=telemetry,
        state=state,
        sensors={t: SensorReading(t, 20, NOW, NOW) for t in sensors},
        mission_id=mission,
    )
    return DroneView(drone, telemetry)


def check(v: DroneView, mission: str = "m1") -> str | None:
    return preflight(v, mission_id=mission, min_battery=0.3, now_ms=NOW, timeout_ms=5000)


def test_requirements_are_served_ids_then_sensor_sets_by_size_then_places_then_any() -> None:
    reqs = [
        Requirement("any"),
        Requirement("near", lat=1, lon=2),
        Requirement("sensors", sensors=("temperature",)),
        Requirement("id", drone_id="drone07"),
        Requirement("sensors", sensors=("camera", "temperature")),
        Requirement("any"),
    ]
    assert priority_order(reqs) == [3, 4, 2, 1, 0, 5]


def test_among_fitting_drones_the_fewest_sensors_then_the_highest_battery_wins() -> None:
    drones = [
        view("a", sensors=("temperature", "camera"), battery=0.99),
        view("b", sensors=("temperature",), battery=0.5),
        view("c", sensors=("temperature",), battery=0.8),
        view("d", battery=0.95),
    ]
    assert [v.drone.drone_id for v in rank(Requirement("sensors", sensors=("temperature",)), drones)] == [
        "c",
        "b",
        "a",
    ]
    assert [v.drone.drone_id for v in rank(Requirement("any"), drones)] == ["d", "c", "b", "a"]


def test_a_place_picks_the_closest_drone_whatever_its_sensors() -> None:
    drones = [
        view("far", lat=40.01),
        view("near", lat=40.001, sensors=("camera", "gas")),
        view("mid", lat=40.005),
    ]
    ranked = rank(Requirement("near", lat=40.0, lon=-8.0), drones)
    assert [v.drone.drone_id for v in ranked] == ["near", "mid", "far"]


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"battery": 0.3}, "battery 30% is not above the pre-flight minimum of 30%"),
        ({"fix": "fix_2d"}, "no 3-D GPS fix (fix_2d)"),
        ({"health": ("accelerometer",)}, "failed health checks: accelerometer"),
        ({"state": DroneState.ERROR}, "in state error"),
        ({"state": DroneState.MANUAL}, "in state manual"),
        ({"mission": "other"}, "assigned to mission other"),
        ({"last_ms": NOW - 6000}, "timed out (no message received recently)"),
    ],
)
def test_the_preflight_check_names_why_a_drone_cannot_fly(kwargs: dict[str, Any], reason: str) -> None:
    assert check(view("drone01", **kwargs)) == reason


def test_the_most_specific_reason_comes_first() -> None:
    degraded = view("drone01", fix="no_fix", state=DroneState.ERROR)
    assert check(degraded) == "no 3-D GPS fix (no_fix)"
    critical = view("drone01", state=DroneState.ERROR)
    critical.drone.errors = [ErrorCode.CRITICAL_BATTERY]
    assert check(critical) == "in state error (critical battery level)"


def test_a_healthy_charged_drone_passes_the_preflight_check() -> None:
    assert check(view("drone01", fix="rtk_fixed")) is None


@pytest.mark.parametrize(
    "raw",
    [
        {"kind": "id", "id": "bad id"},
        {"kind": "sensors", "sensors": []},
        {"kind": "near", "lat": 100, "lon": 0},
        {"kind": "any", "extra": 1},
        {"kind": "fly"},
        "any",
    ],
)
def test_a_malformed_requirement_from_the_sandbox_is_a_security_failure(raw: object) -> None:
    with pytest.raises(MissionAbort) as caught:
        Requirement.parse(raw)
    assert caught.value.cause == "security"
