"""The mission hooks: MissionEndRequested for each cause, CriticalBatteryReturn, assignment."""

from __future__ import annotations

from typing import Any

import pytest

from fleet.domain.errors import DroneNotAssignable, DroneNotInMission, DroneTimedOut
from fleet.domain.events import (
    CriticalBatteryReturn,
    MissionChanged,
    MissionEndCause,
    MissionEndRequested,
)
from fleet.domain.tests.factories import (
    Clock,
    command_status,
    flying,
    kinds,
    lines,
    make_updater,
    system_status,
    telemetry,
)
from fleet.domain.updater import StatusUpdater


def on_mission(**settings: Any) -> tuple[StatusUpdater, Clock]:
    updater, clock = make_updater(**settings)
    updater.apply_telemetry(flying(clock))
    updater.assign_mission("drone01", "m1")
    return updater, clock


def end_requests(events: list) -> list[MissionEndRequested]:
    return [e for e in events if isinstance(e, MissionEndRequested)]


def test_assigning_and_revoking_a_drone_is_reported_and_logged() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    events = updater.assign_mission("drone01", "m1")
    assert events[0] == MissionChanged("drone01", clock.now, None, "m1")
    assert lines(events) == ["Assigned to mission m1"]
    drone = updater.drones["drone01"]
    assert drone.mission_id == "m1" and not drone.assignable
    assert updater.assign_mission("drone01", "m1") == []  # a retry is harmless
    events = updater.release_mission("drone01", "m1")
    assert events[0] == MissionChanged("drone01", clock.now, "m1", None)
    assert lines(events) == ["Revoked from mission m1"]
    assert drone.mission_id is None and drone.assignable


def test_a_drone_cannot_be_taken_by_a_second_mission_nor_released_by_it() -> None:
    updater, _ = on_mission()
    with pytest.raises(DroneNotAssignable, match="already assigned to mission m1"):
        updater.assign_mission("drone01", "m2")
    with pytest.raises(DroneNotInMission):
        updater.release_mission("drone01", "m2")


def test_an_unavailable_drone_cannot_be_assigned() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    clock.advance(1500)  # silent, even before the monitor noticed
    with pytest.raises(DroneTimedOut):
        updater.assign_mission("drone01", "m1")


def test_entering_error_state_on_a_mission_asks_to_end_it() -> None:
    updater, clock = on_mission()
    events = updater.apply_telemetry(flying(clock, healthFail=["gyrometer"]))
    assert end_requests(events) == [
        MissionEndRequested("drone01", clock.now, "m1", MissionEndCause.DRONE_ERROR, "failed health check")
    ]


def test_entering_manual_mode_on_a_mission_asks_to_end_it() -> None:
    updater, clock = on_mission()
    events = updater.apply_status(system_status(clock, "start_manual"))
    assert [e.cause for e in end_requests(events)] == [MissionEndCause.MANUAL]


def test_a_timeout_on_a_mission_asks_to_end_it() -> None:
    updater, clock = on_mission(drone_timeout_ms=1000)
    events = updater.tick(clock.advance(1001))
    requests = end_requests(events)
    assert [(r.cause, r.detail) for r in requests] == [(MissionEndCause.TIMEOUT, "no message for 1.0s")]
    assert kinds(events).index("StateChanged") < kinds(events).index("MissionEndRequested")


def test_a_failed_command_on_a_mission_asks_to_end_it() -> None:
    updater, clock = on_mission()
    events = updater.apply_status(command_status(clock, "goto", "failure", reason="too far"))
    assert [(r.cause, r.detail) for r in end_requests(events)] == [
        (MissionEndCause.CMD_EXEC, "Failure on go to: too far")
    ]


def test_an_automatic_return_on_a_mission_asks_to_end_it() -> None:
    updater, clock = on_mission()
    events = updater.apply_status(system_status(clock, "return"))
    assert [e.cause for e in end_requests(events)] == [MissionEndCause.RETURN]


@pytest.mark.parametrize(("action", "ends"), [("hold", False), ("return", True), ("land", True)])
def test_a_link_loss_ends_the_mission_only_if_the_drone_left_its_task(action: str, ends: bool) -> None:
    updater, clock = on_mission()
    events = updater.apply_status(system_status(clock, "link_loss", action=action))
    assert [e.cause for e in end_requests(events)] == ([MissionEndCause.LINK_LOSS] if ends else [])


def test_the_end_of_a_mission_is_asked_once_per_assignment() -> None:
    updater, clock = on_mission()
    updater.apply_status(command_status(clock, "goto", "failure", reason="x"))
    assert end_requests(updater.apply_status(system_status(clock, "start_manual"))) == []
    updater.release_mission("drone01", "m1")
    updater.apply_status(system_status(clock, "stop_manual"))
    updater.assign_mission("drone01", "m2")
    events = updater.apply_status(command_status(clock, "goto", "failure", reason="x"))
    assert [e.mission_id for e in end_requests(events)] == ["m2"]


def test_a_drone_without_a_mission_asks_nothing() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    events = updater.apply_status(command_status(clock, "goto", "failure", reason="x"))
    events += updater.apply_telemetry(flying(clock, battery=0.01))
    events += updater.apply_status(system_status(clock, "return"))
    assert not [e for e in events if isinstance(e, MissionEndRequested | CriticalBatteryReturn)]


def test_critical_battery_in_flight_on_a_mission_sends_the_drone_home_then_ends_the_mission() -> None:
    updater, clock = on_mission(return_on_critical_battery=True)
    events = updater.apply_telemetry(flying(clock, battery=0.04))
    assert CriticalBatteryReturn("drone01", clock.now, "m1", 0.04) in events
    assert kinds(events).index("CriticalBatteryReturn") < kinds(events).index("MissionEndRequested")
    assert [e.cause for e in end_requests(events)] == [MissionEndCause.DRONE_ERROR]


def test_critical_battery_does_not_send_the_drone_home_when_the_setting_says_no() -> None:
    updater, clock = on_mission(return_on_critical_battery=False)
    events = updater.apply_telemetry(flying(clock, battery=0.04))
    assert "CriticalBatteryReturn" not in kinds(events)
    assert end_requests(events)  # the mission still ends: the drone is in error


@pytest.mark.parametrize(
    "overrides",
    [
        {"armed": False, "landed_state": "on_ground"},
        {"landed_state": "landing"},
        {"flight_mode": "return_to_launch"},
        {"flight_mode": "land"},
    ],
)
def test_critical_battery_sends_no_return_to_a_drone_landed_landing_or_returning(overrides: dict) -> None:
    updater, clock = on_mission()
    assert "CriticalBatteryReturn" not in kinds(
        updater.apply_telemetry(flying(clock, battery=0.04, **overrides))
    )
