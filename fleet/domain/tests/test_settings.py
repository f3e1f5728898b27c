from __future__ import annotations

import pytest

from fleet.domain.settings import FleetSettings, SettingsError


def test_defaults_are_the_documented_ones() -> None:
    settings = FleetSettings.from_environ({})
    assert settings.node_name == "ground"
    assert (settings.cmd_topic, settings.telem_topic, settings.status_topic, settings.sensors_topic) == (
        "cmd",
        "telem",
        "status",
        "sensors",
    )
    assert settings.battery_critical == 0.05
    assert settings.battery_low == 0.15
    assert settings.drone_timeout_ms == 5000
    assert settings.sensor_timeout_ms("temperature") == 0
    assert settings.return_on_critical_battery is True


def test_every_setting_is_read_from_its_environment_variable() -> None:
    settings = FleetSettings.from_environ(
        {
            "FLEETDECK_ROS_NODE": "ground2",
            "FLEETDECK_TOPIC_CMD": "/fleet/cmd",
            "FLEETDECK_TOPIC_TELEM": "/fleet/telem",
            "FLEETDECK_TOPIC_STATUS": "/fleet/status",
            "FLEETDECK_TOPIC_SENSORS": "/fleet/sensors",
            "FLEETDECK_TOPIC_HEARTBEAT": "/fleet/hb",
            "FLEETDECK_HEARTBEAT_PERIOD_MS": "250",
            "FLEETDECK_BATTERY_CRITICAL": "0.15",
            "FLEETDECK_BATTERY_LOW": "0.30",
            "FLEETDECK_DRONE_TIMEOUT_MS": "15000",
            "FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS": "10000",
            "FLEETDECK_MISSION_RETURN_ON_CRITICAL_BATTERY": "false",
            "FLEETDECK_MAX_CLOCK_SKEW_MS": "0",
            "FLEETDECK_MONITOR_PERIOD_MS": "100",
            "FLEETDECK_MAX_DRONES": "50",
        }
    )
    assert settings == FleetSettings(
        node_name="ground2",
        cmd_topic="/fleet/cmd",
        telem_topic="/fleet/telem",
        status_topic="/fleet/status",
        sensors_topic="/fleet/sensors",
        heartbeat_topic="/fleet/hb",
        heartbeat_period_ms=250,
        battery_critical=0.15,
        battery_low=0.30,
        drone_timeout_ms=15000,
        sensor_timeouts_ms={"temperature": 10000},
        return_on_critical_battery=False,
        max_clock_skew_ms=0,
        monitor_period_ms=100,
        max_drones=50,
    )


def test_sensor_timeouts_are_per_type_and_other_types_never_time_out() -> None:
    settings = FleetSettings.from_environ(
        {"FLEETDECK_SENSOR_TIMEOUT_CAMERA_MS": "2000", "FLEETDECK_SENSOR_TIMEOUT_AIR_QUALITY_MS": "300"}
    )
    assert settings.sensor_timeout_ms("camera") == 2000
    assert settings.sensor_timeout_ms("air_quality") == 300
    assert settings.sensor_timeout_ms("temperature") == 0


def test_empty_variables_mean_the_default() -> None:
    assert FleetSettings.from_environ({"FLEETDECK_DRONE_TIMEOUT_MS": "  "}).drone_timeout_ms == 5000


@pytest.mark.parametrize(
    ("variable", "value", "expected"),
    [
        ("FLEETDECK_DRONE_TIMEOUT_MS", "5s", "an integer"),
        ("FLEETDECK_DRONE_TIMEOUT_MS", "0", "at least 1"),
        ("FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS", "-1", "at least 0"),
        ("FLEETDECK_BATTERY_LOW", "15%", "between 0 and 1"),
        ("FLEETDECK_MAX_DRONES", "0", "at least 1"),
        ("FLEETDECK_MAX_DRONES", "1e4", "an integer"),
        ("FLEETDECK_BATTERY_CRITICAL", "1.5", "between 0 and 1"),
        ("FLEETDECK_BATTERY_CRITICAL", "nan", "between 0 and 1"),
        ("FLEETDECK_MISSION_RETURN_ON_CRITICAL_BATTERY", "ture", "a boolean"),
        ("FLEETDECK_TOPIC_CMD", "cmd topic", "ROS 2 topic name"),
        ("FLEETDECK_TOPIC_TELEM", "/telem/", "ROS 2 topic name"),
        ("FLEETDECK_ROS_NODE", "ground/station", "ROS 2 node name"),
        ("FLEETDECK_SENSOR_TIMEOUT_temperature_MS", "10", "FLEETDECK_SENSOR_TIMEOUT_<TYPE>_MS"),
    ],
)
def test_a_bad_value_raises_an_error_naming_the_variable_and_the_value(
    variable: str, value: str, expected: str
) -> None:
    with pytest.raises(SettingsError, match=expected) as caught:
        FleetSettings.from_environ({variable: value})
    assert caught.value.variable == variable
    assert f"{variable}={value.strip()!r}" in str(caught.value)


def test_a_critical_threshold_above_the_low_one_is_refused() -> None:
    with pytest.raises(SettingsError, match="at most FLEETDECK_BATTERY_LOW"):
        FleetSettings.from_environ({"FLEETDECK_BATTERY_CRITICAL": "0.2", "FLEETDECK_BATTERY_LOW": "0.1"})


def test_settings_built_in_code_check_the_thresholds_too() -> None:
    with pytest.raises(ValueError, match="critical"):
        FleetSettings(battery_critical=0.5, battery_low=0.2)


def test_the_sensor_timeouts_cannot_be_changed_after_construction() -> None:
    timeouts = {"temperature": 1000}
    settings = FleetSettings(sensor_timeouts_ms=timeouts)
    timeouts["temperature"] = 0
    assert settings.sensor_timeout_ms("temperature") == 1000
    with pytest.raises(TypeError):
        settings.sensor_timeouts_ms["camera"] = 5  # type: ignore[index]
