"""The sensor node over real ROS 2: fake telemetry from this test's node in, readings out."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from agent.geo import destination
from agent.protocol import validate
from tests.ros_probe import RosProbe, fake_telemetry, wait_until
from tests.support.keys import agent_key_config, drone_signer

FIRE_LAT, FIRE_LON = 40.633400, -8.660815
RATE_MS = 100


@pytest.fixture
def topics() -> dict[str, str]:
    suffix = uuid.uuid4().hex[:8]
    return {"telem": f"/telem_{suffix}", "sensors": f"/sensors_{suffix}"}


def _signed(probe: RosProbe, topics: dict[str, str], message: dict[str, object]) -> None:
    """``message`` signed by the drone it names, as its agent signs."""
    body = json.dumps(message)
    probe.publish(topics["telem"], drone_signer(str(message["droneId"])).seal("telemetry", body))


@pytest.fixture
def sensor(tmp_path: Path, topics: dict[str, str]) -> Iterator[subprocess.Popen[str]]:
    config = {
        "droneId": "drone01",
        "telemTopic": topics["telem"],
        "sensorTopic": topics["sensors"],
        "rate": RATE_MS,
        "environmentTemp": 20,
        "heatSources": [{"coords": {"lat": FIRE_LAT, "lon": FIRE_LON}, "radius": 50, "temp": 60}],
        "keyFile": agent_key_config("drone01")["keyFile"],
    }
    path = tmp_path / "sensor.yml"
    path.write_text(yaml.safe_dump(config))
    process = subprocess.Popen(
        [sys.executable, "-m", "agent.sensors.temperature", "-c", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    yield process
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_it_publishes_the_temperature_at_the_drones_position_at_its_rate(
    sensor: subprocess.Popen[str], topics: dict[str, str]
) -> None:
    with RosProbe() as probe:
        probe.subscribe(topics["sensors"])
        probe.wait_for_subscribers(topics["telem"])
        wait_until(lambda: probe.node.count_publishers(topics["sensors"]) >= 1, 15, "the sensor's publisher")

        # Without a position of its own drone there is nothing to measure.
        for _ in range(10):
            _signed(probe, topics, fake_telemetry("drone99", FIRE_LAT, FIRE_LON))
            time.sleep(0.1)
        assert probe.messages(topics["sensors"]) == []

        _signed(probe, topics, fake_telemetry("drone01", FIRE_LAT, FIRE_LON))
        first = wait_until(lambda: probe.messages(topics["sensors"]), 10, "a reading at the fire")[0]
        assert validate("sensor", first) == first
        assert (first["droneId"], first["type"], first["value"]) == ("drone01", "temperature", 60.0)
        assert abs(first["timestamp"] - time.time() * 1000) < 5_000

        # Half-way to the radius: half-way between 60 and 20.
        lat, lon = destination(FIRE_LAT, FIRE_LON, 90.0, 25.0)
        _signed(probe, topics, fake_telemetry("drone01", lat, lon))
        wait_until(lambda: probe.messages(topics["sensors"])[-1]["value"] == 40.0, 10, "the reading at 25 m")

        # Another drone standing in the fire and malformed telemetry do not move this sensor.
        before = len(probe.messages(topics["sensors"]))
        for _ in range(5):
            _signed(probe, topics, fake_telemetry("drone99", FIRE_LAT, FIRE_LON))
            probe.publish(topics["telem"], drone_signer("drone01").seal("telemetry", "{not json"))
            _signed(probe, topics, {"droneId": "drone01", "timestamp": 1, "position": {"lat": 200}})
            # Unsigned, the drone's own id in the fire: a forgery.
            probe.publish(topics["telem"], fake_telemetry("drone01", FIRE_LAT, FIRE_LON))
            time.sleep(0.2)
        window = probe.messages(topics["sensors"])[before:]
        assert {m["value"] for m in window} == {40.0}
        # 1 s at 100 ms: about ten readings (generous bounds: two shared cores).
        assert 5 <= len(window) <= 15

    assert sensor.poll() is None, "malformed telemetry must not stop the sensor"
    sensor.send_signal(signal.SIGINT)
    output, _ = sensor.communicate(timeout=10)
    assert sensor.returncode == 0
    assert "dropped malformed telemetry" in output
    assert "Refused a telemetry: unsigned" in output
    assert os.environ["ROS_DOMAIN_ID"]  # the run's private domain was inherited
