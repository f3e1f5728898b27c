"""The bridge's ROS 2 node: three subscriptions that only queue, two publishers.

The callbacks run on the EventsExecutor thread and do nothing but hand the serialized payload
(``raw=True``: no ``String`` object is built; fleet/bridge/cdr.py reads it) to the ingest queue,
so the DDS history (``KEEP_LAST``, fleet/bridge/config.py ``TELEMETRY_DEPTH`` for telemetry) never
fills behind slow work.

The subscriptions have no ``message_lost`` event handler, on purpose: with rmw_fastrtps 9.3 taking
that event deadlocks the bridge under load. The executor's ``take_event`` holds the event's mutex
and waits for the DataReader's; a DDS receive thread that finds samples lost holds the DataReader's
and waits for the event's (an AB-BA inversion, ros2/rmw_fastrtps#890), and ``take_event`` keeps the
GIL meanwhile, so every thread of the bridge stops for good: no telemetry, no commands, no
heartbeat. Seen at 1,000 drones on a busy host (bench/bench_frontend.py: the page's telemetry
stopped a few seconds in), within a second of the first lost sample. Samples DDS loses are
therefore not counted by the bridge; ``fleet/tests/test_bridge_node.py`` keeps the handler out.
"""

from __future__ import annotations

import json
import os
from typing import Any

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from agent.protocol import codec
from agent.protocol.signing import Signer
from fleet.bridge.ingest import Ingest
from fleet.domain.settings import FleetSettings


def _qos(depth: int) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth)


class BridgeNode(Node):
    def __init__(
        self,
        settings: FleetSettings,
        ingest: Ingest,
        heartbeat_signers: list[Signer],
        *,
        telemetry_depth: int,
        status_depth: int,
        context: Any = None,
    ):
        super().__init__(settings.node_name, context=context)
        self._heartbeat_signers = heartbeat_signers
        self._cmd_pub = self.create_publisher(String, settings.cmd_topic, _qos(100))
        # The agents' heartbeat subscription is reliable (depth 10); a reliable writer matches it.
        self._heartbeat_pub = self.create_publisher(String, settings.heartbeat_topic, _qos(10))
        for kind, topic, depth in (
            ("telemetry", settings.telem_topic, telemetry_depth),
            ("status", settings.status_topic, status_depth),
            ("sensor", settings.sensors_topic, status_depth),
        ):
            self.create_subscription(String, topic, self._callback(ingest, kind), _qos(depth), raw=True)
        self._source = f"{settings.node_name}:{os.getpid()}"

    @staticmethod
    def _callback(ingest: Ingest, kind: str) -> Any:
        submit = ingest.submit_message

        def on_message(payload: bytes) -> None:
            submit(kind, payload)

        return on_message

    def publish_command(self, payload: str) -> None:
        """Publish a command already sealed for its drone (fleet/bridge/auth.py)."""
        self._cmd_pub.publish(String(data=payload))

    def publish_heartbeat(self) -> None:
        """One heartbeat per ground key, each signed by it: while the ground key is rotated, every
        drone hears one signed by a key it holds."""
        body = json.dumps({"source": self._source, "timestamp": codec.now_ms()})
        for signer in self._heartbeat_signers:
            self._heartbeat_pub.publish(String(data=signer.seal("heartbeat", body)))
