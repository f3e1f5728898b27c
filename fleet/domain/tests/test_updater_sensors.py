"""Sensor detection and the per-type sensor monitor (docs/reference.md, sensors)."""

from __future__ import annotations

from fleet.domain.descriptions import LogLevel
from fleet.domain.events import LogLine, SensorAttached, SensorLost
from fleet.domain.tests.factories import kinds, lines, make_updater, sensor, telemetry


def test_the_first_reading_of_a_type_attaches_the_sensor_and_logs_it() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    events = updater.apply_sensor(sensor(clock, "temperature", 51.98))
    assert events == [
        SensorAttached("drone01", clock.now, "temperature"),
        LogLine("drone01", clock.now, LogLevel.INFO, "Detected temperature sensor"),
    ]
    drone = updater.drones["drone01"]
    assert drone.info()["sensors"] == ["temperature"]
    assert drone.sensor_data() == [{"type": "temperature", "timestamp": clock.now, "value": 51.98}]


def test_later_readings_update_the_value_without_events() -> None:
    updater, clock = make_updater()
    updater.apply_sensor(sensor(clock, value=20.0))
    clock.advance(200)
    assert updater.apply_sensor(sensor(clock, value=21.5)) == []
    reading = updater.drones["drone01"].sensors["temperature"]
    assert (reading.value, reading.timestamp, reading.last_seen_ms) == (21.5, clock.now, clock.now)


def test_each_sensor_type_is_attached_separately() -> None:
    updater, clock = make_updater()
    updater.apply_sensor(sensor(clock, "temperature"))
    events = updater.apply_sensor(sensor(clock, "camera", {"frame": "f1.jpg"}))
    assert lines(events) == ["Detected camera sensor"]
    assert updater.drones["drone01"].info()["sensors"] == ["camera", "temperature"]


def test_a_sensor_message_first_registers_its_drone() -> None:
    updater, clock = make_updater()
    assert kinds(updater.apply_sensor(sensor(clock))) == [
        "Registered",
        "LogLine",
        "SensorAttached",
        "LogLine",
    ]


def test_a_sensor_silent_past_its_type_timeout_is_removed_and_reported() -> None:
    updater, clock = make_updater(sensor_timeouts_ms={"temperature": 1000}, drone_timeout_ms=60_000)
    updater.apply_telemetry(telemetry(clock))
    updater.assign_mission("drone01", "m1")
    updater.apply_sensor(sensor(clock))
    assert updater.tick(clock.advance(1000)) == []
    events = updater.tick(clock.advance(1))
    assert events[0] == SensorLost("drone01", clock.now, "temperature", "m1")
    assert events[1] == LogLine(
        "drone01", clock.now, LogLevel.WARN, "Stopped receiving temperature sensor data for 1.0s"
    )
    assert updater.drones["drone01"].sensors == {}
    # It comes back with its next reading.
    assert lines(updater.apply_sensor(sensor(clock))) == ["Detected temperature sensor"]


def test_a_sensor_type_without_a_timeout_never_times_out() -> None:
    updater, clock = make_updater(sensor_timeouts_ms={"camera": 1000}, drone_timeout_ms=10**9)
    updater.apply_sensor(sensor(clock, "temperature"))
    updater.apply_sensor(sensor(clock, "camera", 1))
    events = updater.tick(clock.advance(3_600_000))
    assert [e.sensor_type for e in events if isinstance(e, SensorLost)] == ["camera"]
    assert list(updater.drones["drone01"].sensors) == ["temperature"]
