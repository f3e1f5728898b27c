"""Every rule of derive_state, each against the rule that would otherwise win."""

from __future__ import annotations

from typing import Any

from fleet.domain.drone import (
    CommandRecord,
    Drone,
    DroneState,
    ErrorCode,
    SensorReading,
    WarningCode,
    derive_state,
    filter_drones,
)
from fleet.domain.tests.factories import Clock, flying, telemetry


def drone_with(telem: dict[str, Any] | None, **fields: Any) -> Drone:
    return Drone("drone01", registered_ms=0, last_message_ms=0, telemetry=telem, **fields)


def record(cmd: str = "goto", state: str = "start") -> CommandRecord:
    return CommandRecord(cmd, "c1", state, cmd, {}, 0)


clock = Clock()


def test_a_drone_without_telemetry_is_unknown() -> None:
    assert derive_state(drone_with(None)) is DroneState.UNKNOWN


def test_a_timed_out_drone_is_unknown_even_with_errors_and_a_command() -> None:
    drone = drone_with(
        flying(clock), timed_out=True, errors=[ErrorCode.CRITICAL_BATTERY], current_command=record()
    )
    assert derive_state(drone) is DroneState.UNKNOWN


def test_a_drone_with_errors_is_in_error_even_when_flown_manually() -> None:
    drone = drone_with(flying(clock), errors=[ErrorCode.HEALTH_CHECK_FAILED], manual=True)
    assert derive_state(drone) is DroneState.ERROR


def test_warnings_alone_do_not_change_the_state() -> None:
    drone = drone_with(telemetry(clock), warnings=[WarningCode.LOW_BATTERY])
    assert derive_state(drone) is DroneState.READY


def test_a_manually_flown_drone_is_manual_even_while_a_command_is_recorded() -> None:
    assert derive_state(drone_with(flying(clock), manual=True, current_command=record())) is DroneState.MANUAL


def test_a_pilot_mode_flight_mode_alone_is_not_manual() -> None:
    assert derive_state(drone_with(telemetry(clock, flight_mode="posctl"))) is DroneState.READY


def test_a_drone_executing_a_command_is_active() -> None:
    assert derive_state(drone_with(flying(clock), current_command=record())) is DroneState.ACTIVE


def test_a_drone_with_only_a_queued_command_is_active() -> None:
    assert derive_state(drone_with(flying(clock), queued_command=record(state="queued"))) is DroneState.ACTIVE


def test_an_autopilot_task_makes_the_drone_active_without_a_known_command() -> None:
    for mode in ("takeoff", "land", "return_to_launch", "mission"):
        assert derive_state(drone_with(flying(clock, flight_mode=mode))) is DroneState.ACTIVE
    for landed in ("taking_off", "landing"):
        assert derive_state(drone_with(flying(clock, landed_state=landed))) is DroneState.ACTIVE


def test_a_drone_disarmed_on_the_ground_after_a_return_or_landing_is_ready() -> None:
    for mode in ("land", "return_to_launch", "mission"):
        assert derive_state(drone_with(telemetry(clock, flight_mode=mode))) is DroneState.READY


def test_an_airborne_drone_with_nothing_to_do_holds() -> None:
    assert derive_state(drone_with(flying(clock))) is DroneState.HOLD


def test_an_armed_drone_whose_landed_state_is_unknown_is_treated_as_airborne() -> None:
    telem = telemetry(clock, armed=True, landed_state="unknown")
    assert derive_state(drone_with(telem)) is DroneState.HOLD
    assert derive_state(drone_with(telemetry(clock, landed_state="unknown"))) is DroneState.READY


def test_a_landed_drone_is_ready_armed_or_not() -> None:
    assert derive_state(drone_with(telemetry(clock))) is DroneState.READY
    assert derive_state(drone_with(telemetry(clock, armed=True))) is DroneState.READY


def test_an_active_drone_is_assignable_but_an_unavailable_or_taken_one_is_not() -> None:
    drone = drone_with(flying(clock), state=DroneState.ACTIVE)
    assert drone.assignable
    for state in (DroneState.UNKNOWN, DroneState.ERROR, DroneState.MANUAL):
        assert not drone_with(flying(clock), state=state).assignable
    assert not drone_with(flying(clock), state=DroneState.READY, mission_id="m1").assignable


def test_info_has_every_documented_key() -> None:
    drone = drone_with(
        flying(clock),
        state=DroneState.ACTIVE,
        current_command=CommandRecord("takeoff", "c1", "start", "Takeoff with altitude 3.0m", {"alt": 3}, 70),
        sensors={"temperature": SensorReading("temperature", 51.98, 72, 72)},
    )
    info = drone.info()
    assert info["droneId"] == "drone01"
    assert info["state"] == "active"
    assert info["currentCommand"] == {
        "cmd": "takeoff",
        "cmdId": "c1",
        "description": "Takeoff with altitude 3.0m",
        "timestamp": 70,
    }
    assert info["sensors"] == ["temperature"]
    assert info["assignableToMission"] is True
    assert (info["mission"], info["errors"], info["warns"]) == (None, [], [])
    assert drone.sensor_data() == [{"type": "temperature", "timestamp": 72, "value": 51.98}]


def test_a_record_round_trips_through_json_types() -> None:
    import json

    drone = drone_with(
        flying(clock),
        state=DroneState.ERROR,
        manual=True,
        current_command=record(),
        queued_command=record(state="queued"),
        errors=[ErrorCode.CRITICAL_BATTERY],
        warnings=[WarningCode.FLIGHT_CONTROLLER_DISCONNECTED],
        sensors={"camera": SensorReading("camera", {"frame": 3}, 5, 6)},
        mission_id="m1",
        mission_end_requested=True,
        revision=7,
    )
    stored = json.loads(json.dumps(drone.to_record()))
    assert "telem" not in stored  # stored under its own key, fresher than a record's copy
    assert Drone.from_record({**stored, "telem": drone.telemetry}) == drone


def test_filters_keep_any_of_the_states_and_all_of_the_sensors() -> None:
    a = drone_with(
        None, state=DroneState.READY, sensors={"temperature": SensorReading("temperature", 1, 0, 0)}
    )
    both = {"temperature": SensorReading("temperature", 1, 0, 0), "camera": SensorReading("camera", 1, 0, 0)}
    b = Drone("b", 0, state=DroneState.HOLD, sensors=both)
    c = Drone("c", 0, state=DroneState.UNKNOWN)
    assert filter_drones([a, b, c]) == [a, b, c]
    assert filter_drones([a, b, c], states=["ready", "hold"]) == [a, b]
    assert filter_drones([a, b, c], sensors=["temperature"]) == [a, b]
    assert filter_drones([a, b, c], sensors=["temperature", "camera"]) == [b]
    assert filter_drones([a, b, c], states=["unknown"], sensors=["camera"]) == []
