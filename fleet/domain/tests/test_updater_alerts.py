"""Errors and warnings (docs/reference.md): battery thresholds, health checks, flight controller, manual."""

from __future__ import annotations

from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import DroneState, ErrorCode, WarningCode
from fleet.domain.events import LogLine
from fleet.domain.tests.factories import flying, kinds, lines, make_updater, system_status, telemetry


def levels(events: list) -> list[LogLevel]:
    return [e.level for e in events if isinstance(e, LogLine)]


def test_battery_at_the_low_threshold_warns_once() -> None:
    updater, clock = make_updater(battery_low=0.15, battery_critical=0.05)
    updater.apply_telemetry(telemetry(clock, battery=0.16))
    events = updater.apply_telemetry(telemetry(clock, battery=0.15))
    assert lines(events) == ["Low battery level (15%)"]
    assert levels(events) == [LogLevel.WARN]
    drone = updater.drones["drone01"]
    assert drone.warnings == [WarningCode.LOW_BATTERY]
    assert drone.state is DroneState.READY  # a warning does not stop the drone
    assert updater.apply_telemetry(telemetry(clock, battery=0.14)) == []


def test_battery_at_the_critical_threshold_is_an_error_that_replaces_the_warning() -> None:
    updater, clock = make_updater(battery_low=0.15, battery_critical=0.05)
    updater.apply_telemetry(telemetry(clock, battery=0.10))
    events = updater.apply_telemetry(telemetry(clock, battery=0.05))
    assert lines(events) == ["Critical battery level (5%)"]
    assert levels(events) == [LogLevel.ERROR]
    drone = updater.drones["drone01"]
    assert drone.errors == [ErrorCode.CRITICAL_BATTERY]
    assert drone.warnings == []
    assert drone.state is DroneState.ERROR


def test_battery_levels_recover_only_past_the_hysteresis() -> None:
    updater, clock = make_updater(battery_low=0.15, battery_critical=0.05)
    updater.apply_telemetry(telemetry(clock, battery=0.04))
    assert updater.apply_telemetry(telemetry(clock, battery=0.06)) == []  # wobble above critical
    events = updater.apply_telemetry(telemetry(clock, battery=0.08))
    assert lines(events) == ["Low battery level (8%)"]
    drone = updater.drones["drone01"]
    assert (drone.errors, drone.warnings, drone.state) == ([], [WarningCode.LOW_BATTERY], DroneState.READY)
    assert updater.apply_telemetry(telemetry(clock, battery=0.16)) == []
    assert lines(updater.apply_telemetry(telemetry(clock, battery=0.9))) == ["Battery level recovered (90%)"]
    assert drone.warnings == []


def test_a_fresh_battery_on_a_critical_drone_clears_everything() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock, battery=0.01))
    updater.apply_telemetry(telemetry(clock, battery=1.0))
    drone = updater.drones["drone01"]
    assert (drone.errors, drone.warnings, drone.state) == ([], [], DroneState.READY)


def test_an_unknown_battery_level_keeps_what_was_known() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock, battery=0.10))
    msg = telemetry(clock)
    msg["battery"] = {"remaining_percent": None, "voltage": None}
    assert updater.apply_telemetry(msg) == []
    assert updater.drones["drone01"].warnings == [WarningCode.LOW_BATTERY]


def test_a_failed_health_check_is_an_error_logged_with_the_failures_until_it_passes() -> None:
    updater, clock = make_updater()
    events = updater.apply_telemetry(telemetry(clock, healthFail=["homePos", "globalPos"]))
    assert lines(events) == ["Registered", "Failed health check: homePos, globalPos"]
    assert levels(events)[-1] is LogLevel.ERROR
    drone = updater.drones["drone01"]
    assert drone.errors == [ErrorCode.HEALTH_CHECK_FAILED]
    assert drone.state is DroneState.ERROR
    assert updater.apply_telemetry(telemetry(clock, healthFail=["homePos"])) == []
    events = updater.apply_telemetry(telemetry(clock))
    assert lines(events) == ["Passed health check"]
    assert drone.errors == [] and drone.state is DroneState.READY


def test_health_and_battery_errors_are_independent() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock, healthFail=["gyrometer"], battery=0.01))
    drone = updater.drones["drone01"]
    assert drone.errors == [ErrorCode.HEALTH_CHECK_FAILED, ErrorCode.CRITICAL_BATTERY]
    updater.apply_telemetry(telemetry(clock, battery=0.01))
    assert drone.errors == [ErrorCode.CRITICAL_BATTERY]
    assert drone.state is DroneState.ERROR


def test_a_flight_controller_disconnection_is_a_warning_until_it_reconnects() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    drone = updater.drones["drone01"]
    events = updater.apply_status(system_status(clock, "disconnect"))
    assert lines(events) == ["Flight controller system disconnected"]
    assert levels(events) == [LogLevel.WARN]
    assert drone.warnings == [WarningCode.FLIGHT_CONTROLLER_DISCONNECTED]
    revision = drone.revision
    updater.apply_status(system_status(clock, "disconnect"))
    assert drone.revision == revision  # nothing changed the second time
    updater.apply_status(system_status(clock, "connect"))
    assert drone.warnings == []
    assert drone.revision == revision + 1


def test_manual_mode_starts_and_stops_with_the_agent_statuses() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    events = updater.apply_status(system_status(clock, "start_manual"))
    assert lines(events) == ["Start manual mode"]
    assert kinds(events)[-1] == "StateChanged"
    assert updater.drones["drone01"].state is DroneState.MANUAL
    events = updater.apply_status(system_status(clock, "stop_manual"))
    assert lines(events) == ["Stop manual mode"]
    assert updater.drones["drone01"].state is DroneState.HOLD


def test_taking_manual_control_ends_the_recorded_commands() -> None:
    from fleet.domain.tests.factories import command_status

    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords={"lat": 1.0, "lon": 2.0, "alt": 3.0}))
    updater.apply_status(system_status(clock, "start_manual"))
    updater.apply_status(system_status(clock, "stop_manual"))
    assert updater.drones["drone01"].current_command is None
    assert updater.drones["drone01"].state is DroneState.HOLD


def test_the_revision_moves_only_when_the_info_changes() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    drone = updater.drones["drone01"]
    before = drone.revision
    updater.apply_telemetry(telemetry(clock, heading=90.0))
    assert drone.revision == before
    updater.apply_telemetry(telemetry(clock, battery=0.1))
    assert drone.revision > before
