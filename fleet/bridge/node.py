"""The bridge's ROS 2 node: three subscriptions that only queue, two publishers.

The callbacks run on the EventsExecutor thread and do nothing but hand the serialized payload
(``raw=True``: no ``String`` object is built; fleet/bridge/cdr.py reads it) to the ingest queue,
so the DDS history (``KEEP_LAST`` with a depth of one second of the target rate) never fills
behind slow work. Messages DDS loses anyway are reported by the ``message_lost`` event and counted.
"""

from __future__ import annotations

import json
import logging
import os
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from agent.protocol import codec
from agent.protocol.signing import Signer
from fleet.bridge.counters import Counters, RateLimitedLog
from fleet.bridge.ingest import Ingest
from fleet.domain.settings import FleetSettings

log = logging.getLogger("fleet.bridge.node")


def _qos(depth: int) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth)


class BridgeNode(Node):
    def __init__(
        self,
        settings: FleetSettings,
        ingest: Ingest,
        counters: Counters,
        heartbeat_signers: list[Signer],
        *,
        telemetry_depth: int,
        status_depth: int,
        context: Any = None,
    ):
        super().__init__(settings.node_name, context=context)
        self._counters = counters
        self._heartbeat_signers = heartbeat_signers
        self._lost_log = RateLimitedLog(log)
        self._cmd_pub = self.create_publisher(String, settings.cmd_topic, _qos(100))
        # The agents' heartbeat subscription is reliable (depth 10); a reliable writer matches it.
        self._heartbeat_pub = self.create_publisher(String, settings.heartbeat_topic, _qos(10))
        for kind, topic, depth in (
            ("telemetry", settings.telem_topic, telemetry_depth),
            ("status", settings.status_topic, status_depth),
            ("sensor", settings.sensors_topic, status_depth),
        ):
            self.create_subscription(
                String,
                topic,
                self._callback(ingest, kind),
                _qos(depth),
                event_callbacks=SubscriptionEventCallbacks(message_lost=self._lost_callback(kind)),
                raw=True,
            )
        self._source = f"{settings.node_name}:{os.getpid()}"

    @staticmethod
    def _callback(ingest: Ingest, kind: str) -> Any:
        submit = ingest.submit_message

        def on_message(payload: bytes) -> None:
            submit(kind, payload)

        return on_message

    def _lost_callback(self, kind: str) -> Any:
        def on_lost(info: Any) -> None:
            lost = int(getattr(info, "total_count_change", 0) or 1)
            self._counters.incr(f"dropped.{kind}.dds_lost", lost)
            total = getattr(info, "total_count", "?")
            self._lost_log.log(logging.ERROR, kind, f"DDS lost {lost} {kind} messages (total {total})")

        return on_lost

    def publish_command(self, payload: str) -> None:
        """Publish a command already sealed for its drone (fleet/bridge/auth.py)."""
        self._cmd_pub.publish(String(data=payload))

    def publish_heartbeat(self) -> None:
        """One heartbeat per ground key, each signed by it: while the ground key is rotated, every
        drone hears one signed by a key it holds."""
        body = json.dumps({"source": self._source, "timestamp": codec.now_ms()})
        for signer in self._heartbeat_signers:
            self._heartbeat_pub.publish(String(data=signer.seal("heartbeat", body)))
