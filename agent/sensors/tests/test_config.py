from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from agent.sensors.config import SensorConfigError, load_sensor_config, validate_sensor_config
from agent.sensors.heat import HeatSource

FULL_SENSOR_FILE = """\
droneId: drone01
telemTopic: /telem
sensorTopic: /sensors
rate: 200
environmentTemp: 20
heatSources:
  - coords:
      lat: 40.633400
      lon: -8.660815
    radius: 50
    temp: 60
"""


def test_it_reads_a_file_with_every_key(tmp_path: Path) -> None:
    path = tmp_path / "sensor.yml"
    path.write_text(FULL_SENSOR_FILE)
    config = load_sensor_config(path)
    assert config.drone_id == "drone01"
    assert (config.telem_topic, config.sensor_topic, config.rate_ms) == ("/telem", "/sensors", 200)
    assert config.environment_c == 20.0
    assert config.heat_sources == (HeatSource(40.6334, -8.660815, 50.0, 60.0),)


def test_only_the_drone_id_is_required() -> None:
    config = validate_sensor_config({"droneId": "drone02"})
    assert (config.telem_topic, config.sensor_topic, config.rate_ms) == ("/telem", "/sensors", 200)
    assert config.heat_sources == ()


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({}, "key droneId is required"),
        ({"droneId": "drone01", "rate": 0}, "key rate: 0 is less than the minimum of 10"),
        ({"droneId": "drone01", "rate": "fast"}, "key rate: 'fast' is not of type 'integer'"),
        ({"droneId": "drone01", "rat": 200}, "unknown key rat"),
        ({"droneId": "drone01", "heatSources": [{"coords": {"lat": 91, "lon": 0}, "radius": 5, "temp": 50}]},
         "key heatSources.0.coords.lat: 91 is greater than the maximum of 90"),
        ({"droneId": "drone01", "heatSources": [{"coords": {"lat": 40, "lon": 0}, "temp": 50}]},
         "key heatSources.0.radius is required"),
        ({"droneId": "drone01", "heatSources": [{"coords": {"lat": 40, "lon": 0}, "radius": -1, "temp": 5}]},
         "key heatSources.0.radius: -1 is less than or equal to the minimum of 0"),
        ({"droneId": "drone01", "environmentTemp": float("nan")},
         "key environmentTemp: must be a finite number"),
        ({"droneId": "bad id!"}, "key droneId"),
    ],
)  # fmt: skip
def test_it_refuses_a_bad_value_naming_the_key(values: dict[str, object], message: str) -> None:
    with pytest.raises(SensorConfigError) as excinfo:
        validate_sensor_config(values, "cfg.yml")
    assert str(excinfo.value).startswith("cfg.yml: ")
    assert message in str(excinfo.value)


def test_a_file_that_is_not_a_mapping_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "sensor.yml"
    path.write_text("- droneId: drone01\n")
    with pytest.raises(SensorConfigError, match="must be a mapping"):
        load_sensor_config(path)


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "sensor.yml"
    path.write_text("droneId: drone01\nrate: [200\n")
    with pytest.raises(SensorConfigError, match=r"invalid YAML at line \d+"):
        load_sensor_config(path)


@pytest.mark.parametrize(
    "content, line",
    [
        ("droneId: drone01\nrate: fast\n", "key rate: 'fast' is not of type 'integer'"),
        ("droneId: drone01\n", "key keyFile is required: readings are signed"),  # with its drone's key
    ],
)
def test_the_cli_exits_2_with_one_line_on_a_bad_config(tmp_path: Path, content: str, line: str) -> None:
    path = tmp_path / "sensor.yml"
    path.write_text(content)
    result = subprocess.run(
        [sys.executable, "-m", "agent.sensors.temperature", "-c", str(path)],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"temperature sensor: {path}: {line}"]


def test_the_cli_exits_2_on_a_missing_file(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "agent.sensors.temperature", "-c", str(tmp_path / "nope.yml")],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert result.returncode == 2
    assert "cannot read the file: No such file or directory" in result.stderr
