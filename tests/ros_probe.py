"""A minimal ROS 2 participant for tests, on its own rclpy context.

Its private :class:`rclpy.Context` means it never clashes with another helper's ``rclpy.init()`` in
the same pytest process. It joins this run's ROS_DOMAIN_ID (exported by the root conftest), records
every message of the topics it subscribes to (the body of each envelope: it reads, it never
acts, so it does not check them) and publishes raw strings.
"""

from __future__ import annotations

import itertools
import json
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from agent.protocol.signing import body_of

_ids = itertools.count(1)


class RosProbe:
    """Subscribe, record, publish; always :meth:`close` it (or use it as a context manager)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        self._string = String
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self.node = rclpy.create_node(f"test_probe_{os.getpid()}_{next(_ids)}", context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._lock = threading.Lock()
        self._records: dict[str, list[dict[str, Any]]] = {}
        self._publishers: dict[str, Any] = {}
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            self._executor.spin_once(timeout_sec=0.05)

    def subscribe(self, topic: str) -> list[dict[str, Any]]:
        """Record every JSON message on ``topic``; returns the (live) list of decoded messages."""
        store: list[dict[str, Any]] = []
        self._records[topic] = store

        def record(msg: Any) -> None:
            with self._lock:
                store.append(json.loads(body_of(msg.data)))

        self.node.create_subscription(self._string, topic, record, 100)
        return store

    def messages(self, topic: str) -> list[dict[str, Any]]:
        """A snapshot of what arrived so far on ``topic``."""
        with self._lock:
            return list(self._records[topic])

    def publish(self, topic: str, data: str | dict[str, Any]) -> None:
        if topic not in self._publishers:
            self._publishers[topic] = self.node.create_publisher(self._string, topic, 100)
        self._publishers[topic].publish(
            self._string(data=data if isinstance(data, str) else json.dumps(data))
        )

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout_s: float = 15.0) -> None:
        """Block until ``count`` subscribers matched ``topic`` (publish before that is lost)."""
        if topic not in self._publishers:
            self._publishers[topic] = self.node.create_publisher(self._string, topic, 100)
        wait_until(
            lambda: self._publishers[topic].get_subscription_count() >= count,
            timeout_s,
            f"{count} subscriber(s) on {topic}",
        )

    def close(self) -> None:
        self._running = False
        self._thread.join(2)
        self._executor.shutdown()
        self.node.destroy_node()
        self._context.try_shutdown()

    def __enter__(self) -> RosProbe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_until(predicate: Callable[[], Any], timeout_s: float, what: str, interval_s: float = 0.05) -> Any:
    """Poll until ``predicate`` returns something truthy; fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(interval_s)


def fake_telemetry(drone_id: str, lat: float, lon: float, alt: float = 10.0) -> dict[str, Any]:
    """A telemetry message valid against TELEMETRY_SCHEMA, as an agent would publish it."""
    return {
        "droneId": drone_id,
        "timestamp": int(time.time() * 1000),
        "armed": True,
        "battery": {"remaining_percent": 0.9, "voltage": 12.3},
        "flight_mode": "hold",
        "gpsInfo": {"fixType": "fix_3d", "satellites": 10},
        "heading": 0.0,
        "healthFail": [],
        "home": {"lat": lat, "lon": lon, "alt": alt},
        "landed_state": "in_air",
        "position": {"lat": lat, "lon": lon, "alt": alt, "relative_alt": 5.0},
        "speed": 0.0,
    }
