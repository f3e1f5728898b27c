"""The bridge's ROS 2 node, built on real rclpy (its own context, this run's ROS domain).

Its subscriptions must never take the ``message_lost`` event: with rmw_fastrtps 9.3 taking it
deadlocks the whole bridge process once DDS loses a sample under load (fleet/bridge/node.py).
The deadlock itself is a race between two threads, seen within seconds at 1,000 drones on a busy
host but not on demand; what the test holds to is the one thing that rules it out, that no event
handler of that kind exists.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from rclpy.context import Context
from rclpy.event_handler import QoSSubscriptionEventType

from agent.ros_env import apply_defaults
from agent.ros_spin import init_ros
from fleet.bridge.node import BridgeNode
from fleet.domain.settings import FleetSettings
from fleet.tests.support import unique_topics


class _Queue:
    """Where the node hands its payloads (the ingest thread's queue in the bridge)."""

    def __init__(self) -> None:
        self.items: list[tuple[str, bytes]] = []

    def submit_message(self, kind: str, payload: bytes) -> None:
        self.items.append((kind, payload))


@pytest.fixture
def node() -> Iterator[BridgeNode]:
    apply_defaults()
    topics = unique_topics()
    settings = FleetSettings(
        cmd_topic=topics["cmd"],
        telem_topic=topics["telem"],
        status_topic=topics["status"],
        sensors_topic=topics["sensors"],
        heartbeat_topic=topics["heartbeat"],
    )
    context = Context()
    init_ros(context)
    ingest: Any = _Queue()
    built = BridgeNode(settings, ingest, [], telemetry_depth=50, status_depth=10, context=context)
    yield built
    built.destroy_node()
    context.try_shutdown()


@pytest.mark.timeout(60)
def test_no_subscription_of_the_bridge_takes_the_message_lost_event(node: BridgeNode) -> None:
    subscriptions = list(node.subscriptions)
    assert len(subscriptions) == 3, "telemetry, statuses and sensors"
    lost = QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
    taking_lost = [s.topic_name for s in subscriptions if any(h.event_type == lost for h in s.event_handlers)]
    assert taking_lost == [], (
        f"{taking_lost} take the message_lost event: rmw_fastrtps 9.3 deadlocks on it under load"
    )
