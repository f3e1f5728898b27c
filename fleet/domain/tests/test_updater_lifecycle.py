"""Registration, drone timeout, reconnection, clock skew and restart of the status updater."""

from __future__ import annotations

import pytest

from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import DroneState
from fleet.domain.errors import DroneNotForgettable, DroneNotFound, FleetFull, MessageRejected, TimestampSkew
from fleet.domain.events import (
    CommandSource,
    DroneForgotten,
    LogLine,
    Reconnected,
    Registered,
    SourceKind,
    StateChanged,
)
from fleet.domain.tests.factories import (
    command_status,
    flying,
    kinds,
    lines,
    make_updater,
    sensor,
    system_status,
    telemetry,
)
from fleet.domain.updater import StatusUpdater


def test_the_first_telemetry_registers_the_drone_and_logs_it() -> None:
    updater, clock = make_updater()
    events = updater.apply_telemetry(telemetry(clock))
    assert kinds(events) == ["Registered", "LogLine", "StateChanged"]
    assert events[0] == Registered("drone01", clock.now)
    assert events[1] == LogLine("drone01", clock.now, LogLevel.INFO, "Registered")
    assert events[2] == StateChanged("drone01", clock.now, DroneState.UNKNOWN, DroneState.READY)
    drone = updater.drones["drone01"]
    assert drone.registered_ms == drone.last_message_ms == clock.now
    assert drone.telemetry is not None and drone.telemetry["armed"] is False


def test_later_telemetry_registers_nothing_and_reports_no_event_when_nothing_changes() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    revision = updater.drones["drone01"].revision
    clock.advance(200)
    assert updater.apply_telemetry(telemetry(clock, speed=0.1)) == []
    assert updater.drones["drone01"].telemetry["speed"] == 0.1  # type: ignore[index]
    assert updater.drones["drone01"].last_message_ms == clock.now
    assert updater.drones["drone01"].revision == revision


def test_a_status_first_registers_the_drone_in_state_unknown() -> None:
    updater, clock = make_updater()
    events = updater.apply_status(system_status(clock, "connect"))
    assert kinds(events)[:2] == ["Registered", "LogLine"]
    assert lines(events) == ["Registered", "Flight controller system connected"]
    assert updater.drones["drone01"].state is DroneState.UNKNOWN


def test_the_drone_times_out_only_after_the_timeout_has_passed() -> None:
    updater, clock = make_updater(drone_timeout_ms=5000)
    updater.apply_telemetry(telemetry(clock))
    assert updater.tick(clock.advance(5000)) == []
    events = updater.tick(clock.advance(1))
    assert kinds(events) == ["LogLine", "StateChanged"]
    assert events[0] == LogLine("drone01", clock.now, LogLevel.WARN, "Stopped receiving messages from drone")
    assert events[1] == StateChanged("drone01", clock.now, DroneState.READY, DroneState.UNKNOWN)
    assert updater.drones["drone01"].timed_out
    assert updater.tick(clock.advance(10_000)) == []  # reported once


def test_tick_uses_the_injected_clock_when_no_time_is_given() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    clock.advance(1001)
    assert "StateChanged" in kinds(updater.tick())


def test_status_messages_keep_a_drone_alive_but_sensor_messages_do_not() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    clock.advance(800)
    updater.apply_status(command_status(clock, "arm", "success"))
    assert updater.tick(clock.advance(800)) == []
    updater.apply_sensor(sensor(clock))
    assert "StateChanged" in kinds(updater.tick(clock.advance(300)))


def test_a_drone_known_only_from_its_sensor_never_times_out() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_sensor(sensor(clock))
    assert updater.tick(clock.advance(60_000)) == []


def test_a_message_after_a_timeout_reconnects_the_drone_and_logs_the_silence() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords={"lat": 1.0, "lon": 2.0, "alt": 3.0}))
    start = clock.now
    updater.tick(clock.advance(1500))
    clock.advance(500)
    events = updater.apply_telemetry(flying(clock))
    assert kinds(events) == ["Reconnected", "LogLine", "StateChanged"]
    assert events[0] == Reconnected("drone01", clock.now, clock.now - start)
    assert lines(events) == ["Reconnected after 2.0s without messages"]
    # What happened to the goto during the silence is unknown: it is forgotten.
    assert events[2] == StateChanged("drone01", clock.now, DroneState.UNKNOWN, DroneState.HOLD)
    assert updater.drones["drone01"].current_command is None


def test_a_sensor_message_does_not_reconnect_a_timed_out_drone() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    updater.tick(clock.advance(2000))
    assert "Reconnected" not in kinds(updater.apply_sensor(sensor(clock)))
    assert updater.drones["drone01"].state is DroneState.UNKNOWN


@pytest.mark.parametrize(("offset", "where"), [(30_001, "ahead of"), (-30_001, "behind")])
def test_a_timestamp_far_from_the_ground_clock_is_rejected_with_a_typed_error(
    offset: int, where: str
) -> None:
    updater, clock = make_updater(max_clock_skew_ms=30_000)
    msg = telemetry(clock, timestamp=clock.now + offset)
    with pytest.raises(
        TimestampSkew, match=f"drone01: timestamp .* is 30.0s {where} the ground clock"
    ) as caught:
        updater.apply_telemetry(msg)
    assert isinstance(caught.value, MessageRejected)
    assert caught.value.code == "timestamp_skew"
    assert caught.value.to_dict()["droneId"] == "drone01"
    assert updater.drones == {}  # nothing registered from a rejected message


def test_a_new_drone_beyond_the_limit_is_rejected_and_the_known_ones_carry_on() -> None:
    updater, clock = make_updater(max_drones=2)
    updater.apply_telemetry(telemetry(clock, "drone01"))
    updater.apply_sensor(sensor(clock, drone_id="drone02"))
    for apply, msg in [
        (updater.apply_telemetry, telemetry(clock, "drone03")),
        (updater.apply_status, system_status(clock, "connect", drone_id="drone03")),
        (updater.apply_sensor, sensor(clock, drone_id="drone03")),
    ]:
        with pytest.raises(FleetFull, match=r"drone03: not registered, .* already keeps 2 drones") as caught:
            apply(msg)
        assert isinstance(caught.value, MessageRejected) and caught.value.code == "fleet_full"
    assert sorted(updater.drones) == ["drone01", "drone02"]  # nothing of drone03 kept
    events = updater.apply_telemetry(telemetry(clock, "drone02", armed=True))
    assert (updater.drones["drone02"].telemetry or {}).get("armed") is True
    assert "Registered" not in kinds(events)


def test_statuses_and_sensor_readings_are_checked_for_clock_skew_too() -> None:
    updater, clock = make_updater(max_clock_skew_ms=1000)
    with pytest.raises(TimestampSkew):
        updater.apply_status(system_status(clock, "connect", timestamp=0))
    with pytest.raises(TimestampSkew):
        updater.apply_sensor({**sensor(clock), "timestamp": clock.now + 5000})


def test_a_timestamp_within_the_skew_is_accepted_and_a_zero_skew_disables_the_check() -> None:
    updater, clock = make_updater(max_clock_skew_ms=30_000)
    assert "Registered" in kinds(updater.apply_telemetry(telemetry(clock, timestamp=clock.now - 30_000)))
    updater, clock = make_updater(max_clock_skew_ms=0)
    assert "Registered" in kinds(updater.apply_telemetry(telemetry(clock, timestamp=0)))


def test_a_restarted_updater_recognises_drones_from_their_records() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    updater.assign_mission("drone01", "m1")
    records = [d.to_record() for d in updater.drones.values()]

    restarted = StatusUpdater(updater.settings, now_ms=clock)
    restarted.restore(records)
    assert restarted.drones["drone01"].mission_id == "m1"
    clock.advance(200)
    assert "Registered" not in kinds(restarted.apply_telemetry(telemetry(clock)))


def test_a_drone_silent_across_a_restart_times_out_then_reconnects() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    restarted = StatusUpdater(updater.settings, now_ms=clock)
    restarted.restore(d.to_record() for d in updater.drones.values())
    clock.advance(10_000)
    assert "StateChanged" in kinds(restarted.tick())
    assert "Reconnected" in kinds(restarted.apply_telemetry(telemetry(clock)))


def test_every_drone_is_tracked_on_its_own() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock, "drone01"))
    clock.advance(600)
    updater.apply_telemetry(telemetry(clock, "drone02"))
    events = updater.tick(clock.advance(600))
    assert {getattr(e, "drone_id", None) for e in events} == {"drone01"}
    assert updater.drones["drone02"].state is DroneState.READY


ADMIN = CommandSource(SourceKind.USER, "alice")


def test_a_timed_out_drone_can_be_forgotten_and_registers_anew_with_its_next_message() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    updater.tick(clock.advance(2000))
    events = updater.forget("drone01", ADMIN)
    assert events == [
        LogLine("drone01", clock.now, LogLevel.INFO, "Forgotten (by user alice)", ADMIN),
        DroneForgotten("drone01", clock.now, ADMIN),
    ]
    assert updater.drones == {}
    assert "Registered" in kinds(updater.apply_telemetry(telemetry(clock)))


def test_a_drone_still_sending_or_on_a_mission_is_not_forgotten() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000)
    updater.apply_telemetry(telemetry(clock))
    with pytest.raises(DroneNotForgettable, match="drone01 is still sending: it would register again"):
        updater.forget("drone01", ADMIN)
    updater.assign_mission("drone01", "m-1")
    updater.tick(clock.advance(2000))
    with pytest.raises(DroneNotForgettable, match="assigned to mission m-1: the mission must release it"):
        updater.forget("drone01", ADMIN)
    with pytest.raises(DroneNotFound):
        updater.forget("drone99", ADMIN)
    assert list(updater.drones) == ["drone01"]


def test_a_drone_known_only_from_its_sensor_can_be_forgotten() -> None:
    updater, clock = make_updater()
    updater.apply_sensor(sensor(clock))  # its agent never spoke
    assert kinds(updater.forget("drone01", ADMIN))[-1] == "DroneForgotten"
