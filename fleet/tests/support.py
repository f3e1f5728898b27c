"""Real processes and nodes for the bridge tests: the bridge as ``manage.py fleet_bridge`` and a
ROS 2 node that talks like a drone (publishes telemetry, statuses, sensor readings; records what
the ground publishes on the command and heartbeat topics)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import redis

from agent.protocol.signing import body_of
from fleet.bridge import keys
from fleet.domain.drone import Drone
from tests.ros_probe import wait_until as wait_for
from tests.support.fleet import ROOT, ManagedProcess
from tests.support.keys import drone_signer, run_keystore

#: The envelope stream of each topic kind (agent/protocol/signing.py).
STREAMS = {"telem": "telemetry", "status": "status", "sensors": "sensor"}


def unique_topics() -> dict[str, str]:
    """Topic names of one test module, so a bridge never hears another module's traffic."""
    base = f"/b{uuid.uuid4().hex[:8]}"
    return {
        "telem": f"{base}/telem",
        "status": f"{base}/status",
        "sensors": f"{base}/sensors",
        "cmd": f"{base}/cmd",
        "heartbeat": f"{base}/ground_heartbeat",
    }


def migrate(database_url: str) -> None:
    subprocess.run(
        [sys.executable, "manage.py", "migrate", "-v0"],
        cwd=ROOT,
        env={**os.environ, "DATABASE_URL": database_url},
        check=True,
        timeout=120,
    )


class BridgeProcess(ManagedProcess):
    """``python manage.py fleet_bridge`` with its own topics, Redis database and SQLite file;
    ``env`` are more environment variables of the bridge."""

    #: The bridge's command line after the interpreter (a subclass runs another entry point).
    ARGV: tuple[str, ...] = ("manage.py", "fleet_bridge")

    def __init__(self, redis_url: str, database_url: str, topics: dict[str, str], **env: str):
        self.redis = redis.Redis.from_url(redis_url, decode_responses=True)
        self.redis.delete(keys.ALIVE)
        variables = {
            "REDIS_URL": redis_url,
            "DATABASE_URL": database_url,
            "FLEETDECK_TOPIC_TELEM": topics["telem"],
            "FLEETDECK_TOPIC_STATUS": topics["status"],
            "FLEETDECK_TOPIC_SENSORS": topics["sensors"],
            "FLEETDECK_TOPIC_CMD": topics["cmd"],
            "FLEETDECK_TOPIC_HEARTBEAT": topics["heartbeat"],
            "FLEETDECK_MISSION_END_HOOK": "fleet.tests.hooks.record_in_redis",
            "FLEETDECK_BRIDGE_DB_FLUSH_MS": "100",
            "FLEETDECK_KEYSTORE": str(run_keystore().root),
            **env,
        }
        super().__init__(f"bridge-{uuid.uuid4().hex[:6]}", [sys.executable, *self.ARGV], variables)
        wait_for(self._alive, 60, "the bridge's alive key")

    def _alive(self) -> bool:
        if self.proc.poll() is not None:
            raise AssertionError(f"bridge exited with {self.proc.returncode}:\n{self.output()}")
        return bool(self.redis.exists(keys.ALIVE))


def _named_drone(data: str) -> str | None:
    try:
        named = json.loads(data).get("droneId")
    except (ValueError, AttributeError):
        return None
    return named if isinstance(named, str) and 0 < len(named) <= 64 else None


class DroneNode:
    """A real rclpy node in its own context, publishing as a drone's agent and sensors would."""

    def __init__(self, topics: dict[str, str]):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import String

        self._String = String
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"test_drone_{uuid.uuid4().hex[:8]}", context=self.context)
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)
        self._pubs = {
            kind: self.node.create_publisher(String, topics[kind], qos)
            for kind in ("telem", "status", "sensors")
        }
        self._lock = threading.Lock()
        #: The commands' bodies, and as published (signed).
        self.commands: list[dict[str, Any]] = []
        self.command_envelopes: list[str] = []
        #: The heartbeats' bodies, and as published (signed).
        self.heartbeats: list[str] = []
        self.heartbeat_envelopes: list[str] = []
        self.on_command: Callable[[dict[str, Any]], None] | None = None
        self.node.create_subscription(String, topics["cmd"], self._command, qos)
        self.node.create_subscription(String, topics["heartbeat"], self._heartbeat, qos)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            self._executor.spin_once(timeout_sec=0.05)

    def _command(self, msg: Any) -> None:
        command = json.loads(body_of(msg.data))
        with self._lock:
            self.command_envelopes.append(msg.data)
            self.commands.append(command)
        if self.on_command is not None:
            self.on_command(command)

    def _heartbeat(self, msg: Any) -> None:
        with self._lock:
            self.heartbeat_envelopes.append(msg.data)
            self.heartbeats.append(body_of(msg.data))

    def wait_matched(self, timeout_s: float = 30) -> None:
        """Until the bridge subscribes to every topic: DDS drops what is published before."""
        wait_for(
            lambda: all(p.get_subscription_count() > 0 for p in self._pubs.values()),
            timeout_s,
            "bridge subscriptions",
        )

    def publish(
        self, kind: str, message: dict[str, Any] | str | bytes, *, drone_id: str | None = None
    ) -> None:
        """A message or its JSON text, signed as ``drone_id`` signs (by default the drone the
        message names, else ``probe01``; a key is provisioned for it first), or (bytes) an
        already serialized ``String`` as a foreign publisher could send it: rclpy publishes bytes
        as they are."""
        if isinstance(message, bytes):
            self._pubs[kind].publish(message)
            return
        data = message if isinstance(message, str) else json.dumps(message)
        if drone_id is None:
            drone_id = _named_drone(data) or "probe01"
        self.publish_unsigned(kind, drone_signer(drone_id).seal(STREAMS[kind], data))

    def publish_unsigned(self, kind: str, data: str) -> None:
        """``data`` as it is: what a publisher without a key sends."""
        self._pubs[kind].publish(self._String(data=data))

    def commands_for(self, drone_id: str) -> list[dict[str, Any]]:
        with self._lock:
            return [c for c in self.commands if c.get("droneId") == drone_id]

    def close(self) -> None:
        import rclpy

        self._running = False
        self._thread.join(2)
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def store_drone(client: redis.Redis, drone: Drone, received_ms: int) -> None:
    """Write ``drone`` as the bridge keeps it: in the fleet set, its record, and its telemetry
    under a key of its own (with the time it was received)."""
    client.sadd(keys.DRONES, drone.drone_id)
    client.set(keys.record(drone.drone_id), json.dumps(drone.to_record()))
    telem = {**(drone.telemetry or {}), "receivedMs": received_ms}
    client.set(keys.telem(drone.drone_id), json.dumps(telem))


def record(client: redis.Redis, drone_id: str) -> dict[str, Any] | None:
    raw = client.get(keys.record(drone_id))
    return None if raw is None else json.loads(raw)


def wait_record(
    client: redis.Redis,
    drone_id: str,
    predicate: Callable[[dict[str, Any]], bool],
    what: str,
    timeout_s: float = 15,
) -> dict[str, Any]:
    def check() -> dict[str, Any] | None:
        rec = record(client, drone_id)
        return rec if rec is not None and predicate(rec) else None

    try:
        return wait_for(check, timeout_s, f"{drone_id}'s record where {what}")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; last record {record(client, drone_id)}") from None


class Subscriber:
    """A Redis subscriber collecting messages on a thread (pub/sub is fire-and-forget: subscribe first)."""

    def __init__(self, client: redis.Redis, *channels: str, pattern: bool = False):
        self._pubsub = client.pubsub(ignore_subscribe_messages=True)
        (self._pubsub.psubscribe if pattern else self._pubsub.subscribe)(*channels)
        self.messages: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            message = self._pubsub.get_message(timeout=0.1)
            if message is not None and message["type"] in ("message", "pmessage"):
                with self._lock:
                    self.messages.append(json.loads(message["data"]))

    def snapshot(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self.messages)

    def wait(
        self, predicate: Callable[[dict[str, Any]], bool], what: str, timeout_s: float = 15
    ) -> dict[str, Any]:
        return wait_for(lambda: next((m for m in self.snapshot() if predicate(m)), None), timeout_s, what)

    def close(self) -> None:
        self._running = False
        self._thread.join(2)
        self._pubsub.close()


def db_rows(path: Path, sql: str, *params: Any) -> list[tuple[Any, ...]]:
    """Rows the bridge wrote, read straight from its SQLite file."""
    import sqlite3

    with sqlite3.connect(path, timeout=10) as conn:
        return conn.execute(sql, params).fetchall()


def wait_rows(path: Path, sql: str, *params: Any, count: int, timeout_s: float = 15) -> list[tuple[Any, ...]]:
    return wait_for(
        lambda: rows if len(rows := db_rows(path, sql, *params)) >= count else None,
        timeout_s,
        f"{count} rows of {sql} {params}; got {len(db_rows(path, sql, *params))}",
    )


def now_s() -> float:
    return time.time()
