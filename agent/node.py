"""The drone agent's ROS 2 node: topics in, topics out, the command core in between.

A small :class:`rclpy.node.Node` subclass: subscriptions to the command and ground-heartbeat topics
hand the JSON they verified to the :class:`~agent.control.CommandWorker` (flight-controller calls
block on ACKs and must not stall the executor); a timer publishes telemetry at
``telemetryRateMs``; the worker publishes statuses. All messages are ``std_msgs/String`` carrying a
signed envelope and JSON: the node seals what it publishes and opens what it receives
(agent/auth.py), so the worker only ever sees what the ground signed.
"""

from __future__ import annotations

import json
import logging
import re
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from agent.auth import AgentAuth
from agent.config import AgentConfig
from agent.control import CommandCore, CommandWorker
from agent.mavlink.driver import FlightController
from agent.mavlink.vehicle import VehicleState
from agent.protocol import encode
from agent.ros_spin import StopRequest, init_ros, shut_down, spin_until_stopped
from agent.telemetry import build_telemetry

log = logging.getLogger("agent")

#: Commands and statuses must not be lost to a burst: reliable, and a deep history.
RELIABLE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
#: Telemetry is superseded by the next sample: a short history is enough.
TELEMETRY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)


def node_name(drone_id: str) -> str:
    """A valid ROS node name for a drone id (which may hold '-' and '.', ROS names may not)."""
    return "agent_" + re.sub(r"[^A-Za-z0-9_]", "_", drone_id)


class AgentNode(Node):
    """One drone's agent node."""

    def __init__(self, drone_id: str, config: AgentConfig, fc: FlightController, auth: AgentAuth):
        super().__init__(node_name(drone_id))
        self.drone_id = drone_id
        self.fc = fc
        self.auth = auth
        self._status_pub = self.create_publisher(String, config.status_topic, RELIABLE_QOS)
        self._telemetry_pub = self.create_publisher(String, config.telemetry_topic, TELEMETRY_QOS)
        self.core = CommandCore(drone_id, config, fc, self._publish_status, counters=auth.counters)
        self.worker = CommandWorker(self.core)
        self.create_subscription(String, config.command_topic, self._on_command, RELIABLE_QOS)
        self.create_subscription(String, config.heartbeat_topic, self._on_heartbeat, TELEMETRY_QOS)
        self.create_timer(config.telemetry_rate_ms / 1000.0, self._publish_telemetry)
        self._no_position_logged = False
        fc.add_listener(self._on_state, self._on_text)
        self.worker.start()

    def _on_command(self, msg: String) -> None:
        # Verified here, before anything reads it, so that no flood of forgeries fills the queue.
        body = self.auth.open("command", msg.data)
        if body is not None:
            self.worker.submit("command", body)

    def _on_heartbeat(self, msg: String) -> None:
        body = self.auth.open("heartbeat", msg.data)
        if body is not None:
            self.worker.submit("heartbeat", body)

    def _publish_status(self, message: dict[str, Any]) -> None:
        self._status_pub.publish(String(data=self.auth.seal("status", encode(message))))

    def _publish_telemetry(self) -> None:
        try:
            message = build_telemetry(self.drone_id, self.fc.state())
            if message is None:
                if not self._no_position_logged:
                    log.info(
                        "%s - No telemetry until the flight controller reports a position", self.drone_id
                    )
                    self._no_position_logged = True
                return
            self._no_position_logged = False
            self._telemetry_pub.publish(String(data=self.auth.seal("telemetry", encode(message))))
        except Exception:  # a bad snapshot must not stop the timer for good
            self.core.counters["errors"] += 1
            log.exception("%s - Telemetry failed", self.drone_id)

    def _on_state(self, state: VehicleState) -> None:
        """Snapshots are polled by the tracker; the listener exists for the status texts."""

    def _on_text(self, severity: int, text: str) -> None:
        # MAV_SEVERITY: 0-3 emergency..error, 4 warning, 5-7 notice..debug.
        level = logging.WARNING if severity <= 4 else logging.INFO
        log.log(level, "%s - Flight controller: %s", self.drone_id, text)

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()


def run(drone_id: str, config: AgentConfig, fc: FlightController, auth: AgentAuth, stop: StopRequest) -> int:
    """Spin the node until ``stop`` is set (SIGINT or SIGTERM, handled by the caller since before
    start-up), then stop it in the order of :mod:`agent.ros_spin`."""
    init_ros()
    node = AgentNode(drone_id, config, fc, auth)
    executor = _make_executor()
    executor.add_node(node)
    log.info(
        "%s - Agent running: commands on %s, statuses on %s, telemetry on %s every %d ms",
        drone_id,
        config.command_topic,
        config.status_topic,
        config.telemetry_topic,
        config.telemetry_rate_ms,
    )
    try:
        spin_until_stopped(executor, stop)
    finally:
        log.info("%s - Counters: %s", drone_id, json.dumps(dict(sorted(auth.counters.items()))))
        log.info("%s - Agent stopping", drone_id)
        shut_down(executor, node)
    return 0


def _make_executor() -> SingleThreadedExecutor:
    """The default executor: the agent handles a few messages a second, so the lower cost per
    message of rclpy's EventsExecutor (docs/performance.md) would not show. Either works with the
    command worker publishing statuses from its own thread (see :func:`agent.ros_spin.spin_until_stopped`)."""
    return SingleThreadedExecutor()
