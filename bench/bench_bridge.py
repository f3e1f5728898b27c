"""Benchmark of the fleet bridge: N synthetic drones at 5 Hz through ROS 2 into Redis.

For each N it starts a real ``manage.py fleet_bridge`` (private topics, a fresh Redis database and
SQLite file), a Redis subscriber on ``fd:telem:*`` in this process, and ``bench/load_telemetry.py``
as the publisher; then reports messages ingested per second, the bridge's CPU (% of one core,
psutil), loss (published vs. seen by the Redis subscriber, and the bridge's own counters) and the
publish -> Redis subscriber latency (p50/p99/max, from the ``sentNs`` stamp). Not a test.

    .venv/bin/python bench/bench_bridge.py [--drones 10,100,500,1000] [--seconds 20]

While the load runs, a ROS 2 node in this process answers ``arm`` commands for drone ``load0000``
sent with ``FleetClient.send_and_wait`` every 100 ms, timing client -> agent and status -> client.

Measured 2026-12-12, 2 vCPUs shared with other work (load average 7.5-9), 20 s per row, history
at its default of one row per drone per second:

    drones  msg/s  lost  bridge CPU  pub->Redis p50/p99   client->agent p50/p99  status->client p50/p99
    10        50     0      5 %       0.9 / 108 ms          3.0 / 12 ms            1.8 / 13 ms
    100      500     0     17 %       0.5 / 9 ms            3.4 / 18 ms            2.1 / 12 ms
    500     2500     0     36 %       1.1 / 94 ms           4.5 / 54 ms            2.9 / 73 ms
    1000    4999     0     45 %       2.3 / 337 ms          4.9 / 117 ms           3.4 / 219 ms
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import ROOT, CpuMeter, TelemetryProbe, bridge_env, migrate, percentile, start_bridge

from agent.ros_env import apply_defaults
from tests.isolation import claim_ros_domain

REDIS_DB = 8


class CommandProbe:
    """Plays the agent of drone ``load0000`` for commands: records when each command arrives on the
    cmd topic and answers at once with a ``success`` status, while :meth:`run` sends commands with
    the fleet client and times both legs: client -> agent, and agent status -> client."""

    def __init__(self, redis_url: str, cmd_topic: str, status_topic: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from fleet.client import FleetClient
        from fleet.domain.settings import FleetSettings

        self._String = String
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
        self.node = rclpy.create_node(f"bench_cmd_{uuid.uuid4().hex[:6]}")
        self._status = self.node.create_publisher(String, status_topic, qos)
        self.node.create_subscription(String, cmd_topic, self._on_command, qos)
        self.arrived: dict[str, int] = {}
        self.answered: dict[str, int] = {}
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self.client = FleetClient(redis_url, settings=FleetSettings(drone_timeout_ms=60_000))
        self.to_agent_ns: list[int] = []
        self.to_client_ns: list[int] = []
        self.failures = 0

    def _spin(self) -> None:
        while self._spinning:
            self._executor.spin_once(timeout_sec=0.05)

    def _on_command(self, msg: Any) -> None:
        now = time.time_ns()
        command = json.loads(msg.data)
        self.arrived[command["cmdId"]] = now
        status = {"droneId": command["droneId"], "timestamp": now // 1_000_000, "command": command["cmd"],
                  "cmdId": command["cmdId"], "state": "success"}  # fmt: skip
        self.answered[command["cmdId"]] = time.time_ns()
        self._status.publish(self._String(data=json.dumps(status)))

    def run(self, keep_going: Any, drone_id: str = "load0000") -> None:
        from fleet.domain.events import CommandSource, SourceKind

        source = CommandSource(SourceKind.USER, "bench")
        while self._status.get_subscription_count() == 0 or self.client.drone(drone_id) is None:
            time.sleep(0.1)
        while keep_going():
            started = time.time_ns()
            cmd_id, status = self.client.send_and_wait(
                drone_id, {"mode": "action", "cmd": "arm"}, source, "end", 5.0
            )
            done = time.time_ns()
            if status is None or cmd_id not in self.arrived:
                self.failures += 1
            else:
                self.to_agent_ns.append(self.arrived[cmd_id] - started)
                self.to_client_ns.append(done - self.answered[cmd_id])
            time.sleep(0.1)

    def close(self) -> None:
        self._spinning = False
        self._thread.join(2)
        self._executor.shutdown()
        self.node.destroy_node()


def ms(values_ns: list[int], q: float) -> float:
    return percentile(values_ns, q) / 1e6


def run_one(n: int, seconds: float, redis_url: str, database_url: str, log_dir: Path) -> dict[str, Any]:
    import redis

    client = redis.Redis.from_url(redis_url, decode_responses=True)
    client.flushdb()
    env = bridge_env(os.environ, redis_url, database_url)
    bridge = start_bridge(env, log_dir / f"bridge-{n}.log", client)
    try:
        sub = TelemetryProbe(redis_url)
        sub.start()
        cpu = CpuMeter(bridge.pid).start()
        argv = [sys.executable, "bench/load_telemetry.py", "-n", str(n), "--seconds", str(seconds)]
        gen = subprocess.Popen(
            [*argv, "--topic", env["FLEETDECK_TOPIC_TELEM"]],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        probe = CommandProbe(redis_url, env["FLEETDECK_TOPIC_CMD"], env["FLEETDECK_TOPIC_STATUS"])
        try:
            probe.run(lambda: gen.poll() is None)
        finally:
            probe.close()
        out, _ = gen.communicate(timeout=60)
        if gen.returncode != 0:
            raise RuntimeError(f"load generator failed with {gen.returncode}")
        published = json.loads(out.strip().splitlines()[-1])
        # Wait for the tail: until the subscriber has everything or stops growing for 2 s.
        last, still = sub.count, time.monotonic()
        while sub.count < published["published"] and time.monotonic() - still < 2:
            time.sleep(0.1)
            if sub.count != last:
                last, still = sub.count, time.monotonic()
        cpu.stop()
        time.sleep(1.2)  # one counter flush
        counters = {k: int(v) for k, v in client.hgetall("fd:bridge:counters").items()}
        sub.stop()
    finally:
        bridge.stop()
    load = os.getloadavg()[0]
    busy_s = published["seconds"]
    dropped = {k: v for k, v in counters.items() if k.startswith("dropped.")}
    return {
        "drones": n,
        "load_avg": round(load, 1),
        "all_acked": published.get("all_acked"),
        "published": published["published"],
        "publish_rate": published["rate"],
        "received_by_bridge": counters.get("received.telemetry", 0),
        "written_to_redis": counters.get("written.telemetry", 0),
        "seen_by_subscriber": sub.count,
        "lost": published["published"] - sub.count,
        "dropped_counters": dropped,
        "ingest_rate": round(sub.count / busy_s, 1),
        "bridge_cpu_pct": round(cpu.percent, 1),
        "p50_ms": round(ms(sub.latencies, 0.50), 2),
        "p99_ms": round(ms(sub.latencies, 0.99), 2),
        "max_ms": round(ms(sub.latencies, 1.0), 2),
        "commands": len(probe.to_agent_ns),
        "command_failures": probe.failures,
        "cmd_to_agent_p50_ms": round(ms(probe.to_agent_ns, 0.50), 2),
        "cmd_to_agent_p99_ms": round(ms(probe.to_agent_ns, 0.99), 2),
        "status_to_client_p50_ms": round(ms(probe.to_client_ns, 0.50), 2),
        "status_to_client_p99_ms": round(ms(probe.to_client_ns, 0.99), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", default="10,100,500,1000")
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()

    apply_defaults()
    claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy

    rclpy.init()
    from webapp.redis_server import ensure_redis

    redis_url = ensure_redis().rsplit("/", 1)[0] + f"/{REDIS_DB}"
    with tempfile.TemporaryDirectory(prefix="bench-bridge-") as tmp:
        database_url = f"sqlite:///{tmp}/db.sqlite3"
        migrate({**os.environ, "DATABASE_URL": database_url})
        print(f"ROS_DOMAIN_ID={claim.domain_id}, Redis {redis_url}, {os.cpu_count()} CPUs, "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)  # fmt: skip
        header = ("drones", "load_avg", "published", "seen_by_subscriber", "lost", "ingest_rate",
                  "bridge_cpu_pct", "p50_ms", "p99_ms", "max_ms")  # fmt: skip
        print(" | ".join(header), flush=True)
        results = []
        for n in (int(x) for x in args.drones.split(",")):
            row = run_one(n, args.seconds, redis_url, database_url, Path(tmp))
            results.append(row)
            print(" | ".join(str(row[h]) for h in header), "| dropped:", row["dropped_counters"] or "none",
                  f"| bridge received {row['received_by_bridge']}, wrote {row['written_to_redis']}",
                  f"| {row['commands']} commands: client->agent p50/p99 {row['cmd_to_agent_p50_ms']}/"
                  f"{row['cmd_to_agent_p99_ms']} ms, status->client {row['status_to_client_p50_ms']}/"
                  f"{row['status_to_client_p99_ms']} ms, {row['command_failures']} failed",
                  flush=True)  # fmt: skip
        print(json.dumps(results, indent=1))
    rclpy.shutdown()
    claim.release()


if __name__ == "__main__":
    main()
