"""Benchmark of the mission application: launch latency and how many missions one host runs.

Starts, on a private Redis database and a fresh SQLite file: the fleet bridge, daphne (the API and
``/ws/missions``), one mission worker (``celery worker --pool threads``) and beat with the
reaper; and in this process a ROS 2 node that publishes the telemetry of N synthetic drones (ready
on the ground, at 2 Hz) and listens on the command topic. Prints:

- launch: ``POST /api/missions`` sent -> the mission's first command (``arm``) arrives on the ROS 2
  command topic, p50/p99 over ``--runs`` missions launched one after the other. Both ends are this
  process's clock. Each is then cancelled while it waits for the drone's answer: ``DELETE`` sent ->
  its 200 with the mission ended (p50, max);
- concurrency: for each level L of ``--levels``, L two-drone missions launched at once (each
  ``assign(ANY, ANY)``, a log line, ``sleep``, a log line; no flight commands, the synthetic drones
  do not fly) with 2L drones, followed on ``/ws/missions``: how many ended ``finished`` and how many
  of those the websocket showed every status of (pending, running, finished) within
  ``STREAM_GRACE_S`` of the last end, and whether all ran at one moment (the last started before
  the first ended; raise ``--hold`` when starting them takes longer). The figure is the largest L
  with every mission finished, all at once, and none of its statuses missed.

    .venv/bin/python bench/bench_missions.py [--runs 30] [--levels 10,25,50,75] [--hold 10]

Not a test: it asserts nothing, it prints figures (and the load average: the host is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
import urllib.request
import uuid
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (
    PYTHON,
    Child,
    bench_keystore,
    bridge_env,
    create_user,
    free_port,
    migrate,
    percentile,
    ros_bench_session,
    start_bridge,
    start_daphne,
)

REDIS_DB = 15
#: How long after the last mission ended its events may still arrive on the websocket.
STREAM_GRACE_S = 10.0
WORKER_ENV = {
    "FLEETDECK_MISSION_HEARTBEAT_TTL_S": "10",
    "FLEETDECK_MISSION_DISPATCH_PERIOD_S": "0.5",
    "FLEETDECK_MISSION_SPARES": "4",
}


class Fleet:
    """The synthetic drones: telemetry out, the first command of each drone in (with its time)."""

    def __init__(self, topics: dict[str, str], count: int):
        import rclpy
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from agent.protocol.keystore import Keystore
        from agent.protocol.signing import Signer, body_of
        from tests.ros_probe import fake_telemetry

        self._fake, self._String = fake_telemetry, String
        self._keystore, self._Signer, self._body_of = Keystore(bench_keystore()), Signer, body_of
        self._signers: dict[str, Any] = {}
        self.node = rclpy.create_node(f"bench_missions_{uuid.uuid4().hex[:6]}")
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
        self.pub = self.node.create_publisher(String, topics["telem"], qos)
        self.node.create_subscription(String, topics["cmd"], self._command, qos)
        self.ids = [f"bench{i:03d}" for i in range(count)]
        self.commands: dict[str, list[tuple[float, str]]] = {}
        self._lock = threading.Lock()
        self._running = True
        self._executor = rclpy.executors.SingleThreadedExecutor()
        self._executor.add_node(self.node)
        threading.Thread(target=self._executor.spin, daemon=True).start()
        self._thread = threading.Thread(target=self._publish, daemon=True)
        self._thread.start()

    def resize(self, count: int) -> None:
        self.ids = [f"bench{i:03d}" for i in range(count)]

    def _publish(self) -> None:
        while self._running:
            for index, drone_id in enumerate(list(self.ids)):
                message = self._fake(drone_id, 40.0 + index * 1e-4, -8.0)
                message.update({"armed": False, "landed_state": "on_ground", "flight_mode": "ready"})
                sealed = self._signer(drone_id).seal("telemetry", json.dumps(message))
                self.pub.publish(self._String(data=sealed))
            time.sleep(0.5)

    def _signer(self, drone_id: str) -> Any:
        """Signs as ``drone_id``'s agent would, with its key from the bridge's keystore."""
        if drone_id not in self._signers:
            self._signers[drone_id] = self._Signer(self._keystore.ensure_drone_key(drone_id)[0])
        return self._signers[drone_id]

    def _command(self, message: Any) -> None:
        arrived = time.monotonic()
        body = json.loads(self._body_of(message.data))  # signed by the bridge; timing is measured, not trust
        with self._lock:
            self.commands.setdefault(body["droneId"], []).append((arrived, body["cmd"]))

    def first_command_after(self, since: float) -> tuple[float, str] | None:
        with self._lock:
            later = [c for cmds in self.commands.values() for c in cmds if c[0] >= since]
        return min(later) if later else None

    def stop(self) -> None:
        self._running = False
        self._thread.join(2)
        self._executor.shutdown()
        self.node.destroy_node()


class Api:
    def __init__(self, base_url: str, token: str):
        self.base_url, self.token = base_url, token

    def request(self, method: str, path: str, body: Any = None) -> tuple[int, Any]:
        data = None if body is None else json.dumps(body).encode()
        headers = {"Authorization": f"Token {self.token}", "Content-Type": "application/json"}
        req = urllib.request.Request(self.base_url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=60) as reply:
                return reply.status, json.loads(reply.read() or b"null")
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read() or b"null")


def wait_drones(api: Api, ids: list[str], timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status, drones = api.request("GET", "/api/drones?state=ready")
        if status == 200 and {d["info"]["droneId"] for d in drones} >= set(ids):
            return
        time.sleep(0.5)
    raise RuntimeError(f"the synthetic drones never all showed ready: {ids}")


def wait_ended(api: Api, mission_id: str, timeout_s: float = 120) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        _, mission = api.request("GET", f"/api/missions/{mission_id}")
        if mission["status"] in ("finished", "failed", "cancelled"):
            return mission
        time.sleep(0.1)
    raise RuntimeError(f"mission {mission_id} did not end within {timeout_s} s")


def bench_launch(api: Api, fleet: Fleet, runs: int) -> dict[str, float]:
    took, cancels = [], []
    for _ in range(runs):
        started = time.monotonic()
        status, mission = api.request("POST", "/api/missions", {"source": "d = assign(ANY)\narm(d)\n"})
        if status != 201:
            raise RuntimeError(f"launch refused: {status} {mission}")
        deadline = started + 30
        while (first := fleet.first_command_after(started)) is None and time.monotonic() < deadline:
            time.sleep(0.001)
        if first is None:
            raise RuntimeError(f"no command of mission {mission['id']} within 30 s")
        took.append(first[0] - started)
        cancelled = time.monotonic()
        status, _ = api.request("DELETE", f"/api/missions/{mission['id']}")
        if status == 200:  # it ended within the DELETE (202: still ending)
            cancels.append(time.monotonic() - cancelled)
        wait_ended(api, mission["id"])
    return {
        "runs": runs,
        "p50_ms": round(percentile(took, 0.5) * 1000, 1),
        "p99_ms": round(percentile(took, 0.99) * 1000, 1),
        "max_ms": round(max(took) * 1000, 1),
        "cancel_p50_ms": round(percentile(cancels, 0.5) * 1000, 1),
        "cancel_max_ms": round(max(cancels) * 1000, 1),
        "cancel_not_ended_in_time": runs - len(cancels),
    }


class MissionStream:
    """``/ws/missions``: every status event, by mission."""

    def __init__(self, url: str):
        from websockets.sync.client import connect

        self.statuses: dict[str, list[str]] = {}
        self._ws = connect(url, open_timeout=30, max_size=None)
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for text in self._ws:
                frame = json.loads(text)
                for event in frame.get("events", []):
                    if event["kind"] == "status":
                        self.statuses.setdefault(event["missionId"], []).append(event["status"])
        except ConnectionClosed:
            pass

    def close(self) -> None:
        self._ws.close()
        self._thread.join(5)


def bench_level(api: Api, fleet: Fleet, stream: MissionStream, level: int, hold_s: float) -> dict[str, Any]:
    fleet.resize(2 * level)
    wait_drones(api, fleet.ids, 120)
    source = f'a, b = assign(ANY, ANY)\nlog("got", a.id, b.id)\nsleep({hold_s} * s)\nlog("end")\n'
    ids: list[str] = []
    lock = threading.Lock()

    def launch() -> None:
        status, mission = api.request("POST", "/api/missions", {"source": source})
        if status == 201:
            with lock:
                ids.append(mission["id"])

    threads = [threading.Thread(target=launch) for _ in range(level)]
    started = time.monotonic()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(120)
    ended = [wait_ended(api, mission_id, hold_s + 300) for mission_id in ids]
    finished = [m for m in ended if m["status"] == "finished"]

    def complete() -> list[dict[str, Any]]:
        return [m for m in finished if stream.statuses.get(m["id"]) == ["pending", "running", "finished"]]

    deadline = time.monotonic() + STREAM_GRACE_S  # the last events may still be on their way
    while len(complete()) < len(finished) and time.monotonic() < deadline:
        time.sleep(0.1)
    seen = complete()
    causes = Counter(f"{m['status']}/{m['cause']}" for m in ended)
    return {
        "missions": level,
        "launched": len(ids),
        "finished": len(finished),
        "all_statuses_seen": len(seen),
        "outcomes": dict(causes),
        "failures": sorted({m["detail"] for m in ended if m["status"] != "finished"})[:3],
        "overlap": max(m["startedMs"] for m in ended) < min(m["endedMs"] for m in ended),
        "wall_s": round(time.monotonic() - started, 1),
        "load_average": round(os.getloadavg()[0], 2),
    }


def run_all(redis_url: str, runs: int, levels: list[int], hold_s: float) -> dict[str, Any]:
    import rclpy
    import redis

    rclpy.init()
    client = redis.Redis.from_url(redis_url)
    client.flushdb()
    results: dict[str, Any] = {}
    children: list[Child] = []
    with tempfile.TemporaryDirectory(prefix="bench-missions-") as tmp:
        env = bridge_env(os.environ, redis_url, f"sqlite:///{tmp}/db.sqlite3")
        env.update({**WORKER_ENV, "FLEETDECK_VAR_DIR": tmp})
        migrate(env)
        token = create_user(env, "bench-operator", "operator")
        topics = {k: env[f"FLEETDECK_TOPIC_{k.upper()}"] for k in ("telem", "cmd")}
        fleet = Fleet(topics, 1)
        try:
            children.append(start_bridge(env, Path(tmp) / "bridge.log", client))
            port = free_port("tcp")
            children.append(start_daphne(env, port, Path(tmp) / "daphne.log"))
            worker = [PYTHON, "-m", "celery", "-A", "webapp", "worker", "--pool", "threads", "--concurrency",
                      "128", "-Q", "missions,housekeeping", "-B", "--loglevel", "WARNING"]  # fmt: skip
            children.append(Child(worker, env, Path(tmp) / "worker.log"))
            api = Api(f"http://127.0.0.1:{port}", token)
            wait_drones(api, fleet.ids)
            time.sleep(3)  # the worker's spare sandboxes
            results["launch"] = bench_launch(api, fleet, runs)
            print("POST /api/missions -> first command on the ROS 2 topic", results["launch"], flush=True)
            stream = MissionStream(f"ws://127.0.0.1:{port}/ws/missions?token={token}")
            results["concurrency"] = []
            for level in levels:
                row = bench_level(api, fleet, stream, level, hold_s)
                results["concurrency"].append(row)
                print("concurrent two-drone missions", row, flush=True)
            stream.close()
            # all_statuses_seen counts finished missions only: equal to the level, all finished too;
            # "overlap": they all ran at one moment (the last started before the first ended).
            clean = [
                r["missions"]
                for r in results["concurrency"]
                if r["all_statuses_seen"] == r["missions"] and r["overlap"]
            ]
            results["max_concurrent_without_missed_status"] = max(clean, default=0)
        finally:
            for child in reversed(children):
                child.stop()
            fleet.stop()
    client.flushdb()
    rclpy.shutdown()
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--levels", default="10,25,50,75")
    parser.add_argument("--hold", type=float, default=10.0, help="seconds each concurrent mission sleeps")
    args = parser.parse_args()
    with ros_bench_session() as base_url:
        levels = [int(x) for x in args.levels.split(",")]
        results = run_all(base_url.rsplit("/", 1)[0] + f"/{REDIS_DB}", args.runs, levels, args.hold)
    print(json.dumps(results, indent=1))
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
