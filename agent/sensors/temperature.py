"""Simulated temperature sensor node.

``python -m agent.sensors.temperature -c sensor.yml`` follows one drone's telemetry and publishes,
every ``rate`` ms, the temperature at its last known position on the sensor topic as
``{droneId, type: "temperature", value, timestamp}``. Until the drone has reported a position there
is nothing to measure, so nothing is published. Telemetry of other drones is ignored; malformed
telemetry is dropped with a log line and never stops the node. Readings are signed with the
drone's key, and only telemetry signed with it is followed (agent/auth.py).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from agent.auth import AgentAuth, AuthError, load_drone_keys
from agent.protocol import ProtocolError, encode, loads, now_ms, validate
from agent.ros_env import apply_defaults
from agent.ros_spin import StopRequest, init_ros, shut_down, spin_until_stopped
from agent.sensors.config import SensorConfig, SensorConfigError, load_sensor_config
from agent.sensors.heat import temperature_at

if TYPE_CHECKING:
    from rclpy.node import Node
    from std_msgs.msg import String

SENSOR_TYPE = "temperature"
#: Readings are rounded: a simulated sensor with 15 significant digits would be a lie.
DECIMALS = 2
#: How far the drone's telemetry may be stamped from this node's clock (the same host's).
SIGNATURE_WINDOW_MS = 10_000


def reading(config: SensorConfig, lat_deg: float, lon_deg: float, timestamp_ms: int) -> dict[str, Any]:
    """The sensor message for a position, as published (valid against ``SENSOR_SCHEMA``)."""
    value = temperature_at(lat_deg, lon_deg, config.environment_c, config.heat_sources)
    return {
        "droneId": config.drone_id,
        "type": SENSOR_TYPE,
        "value": round(value, DECIMALS),
        "timestamp": timestamp_ms,
    }


def position_from_telemetry(raw: str, drone_id: str) -> tuple[float, float] | None:
    """(lat, lon) from one telemetry message if it is this drone's, ``None`` if it is another
    drone's; raises :class:`ProtocolError` when the message is malformed."""
    message = loads(raw)
    if message.get("droneId") != drone_id:
        return None
    validate("telemetry", message)
    position = message["position"]
    return float(position["lat"]), float(position["lon"])


def _build_node(config: SensorConfig, auth: AgentAuth) -> Node:
    """Create the rclpy node; imported lazily so config errors never pay for ROS start-up."""
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    class TemperatureSensor(Node):
        """Subscribes to telemetry, publishes a reading on a timer."""

        def __init__(self) -> None:
            super().__init__(f"temperature_sensor_{config.drone_id.replace('-', '_').replace('.', '_')}")
            self._position: tuple[float, float] | None = None
            self._dropped = 0
            # Best effort matches both reliable and best-effort telemetry publishers; only the
            # latest position matters, so a lost sample is harmless.
            telemetry_qos = QoSProfile(
                depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
            )
            self.create_subscription(String, config.telem_topic, self._on_telemetry, telemetry_qos)
            self._publisher = self.create_publisher(String, config.sensor_topic, 10)
            self.create_timer(config.rate_ms / 1000.0, self._publish)
            self.get_logger().info(
                f"temperature sensor for {config.drone_id}: {config.telem_topic} -> {config.sensor_topic} "
                f"every {config.rate_ms} ms, {len(config.heat_sources)} heat source(s), "
                f"environment {config.environment_c} C"
            )

        def _on_telemetry(self, msg: String) -> None:
            body = auth.open("telemetry", msg.data)
            if body is None:
                return  # another drone's, or forged: counted and logged by auth
            try:
                position = position_from_telemetry(body, config.drone_id)
            except ProtocolError as exc:
                self._dropped += 1
                self.get_logger().warning(
                    f"dropped malformed telemetry ({self._dropped} so far): {exc}", throttle_duration_sec=5.0
                )
                return
            if position is not None:
                self._position = position

        def _publish(self) -> None:
            if self._position is None:
                return
            lat, lon = self._position
            out = String()
            out.data = auth.seal(f"sensor.{SENSOR_TYPE}", encode(reading(config, lat, lon, now_ms())))
            self._publisher.publish(out)

    return TemperatureSensor()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: exit status 2 and one line on a bad configuration, 0 on Ctrl-C or SIGTERM."""
    parser = argparse.ArgumentParser(
        prog="python -m agent.sensors.temperature",
        description="Simulated temperature sensor.",
    )
    parser.add_argument(
        "-c",
        "--config",
        required=True,
        help="YAML file: droneId, telemTopic, sensorTopic, rate, environmentTemp, heatSources",
    )
    args = parser.parse_args(argv)
    try:
        config = load_sensor_config(args.config)
        if config.key_file is None:
            raise SensorConfigError(f"{args.config}: key keyFile is required: readings are signed")
        auth = AgentAuth(
            config.drone_id, load_drone_keys(config.drone_id, config.key_file), [], SIGNATURE_WINDOW_MS
        )
    except (SensorConfigError, AuthError) as exc:
        sys.stderr.write(f"temperature sensor: {exc}\n")
        return 2

    apply_defaults()
    with StopRequest() as stop:
        with stop.exiting_at_once("temperature sensor"):  # nothing to wind down while importing rclpy
            from rclpy.executors import SingleThreadedExecutor
        init_ros()
        node = _build_node(config, auth)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            spin_until_stopped(executor, stop)
        finally:
            shut_down(executor, node)
    return 0


if __name__ == "__main__":
    sys.exit(main())
