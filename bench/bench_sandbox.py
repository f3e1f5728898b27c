"""Benchmark of the mission sandbox: what running mission code in its own process costs.

Runs missions through ``missions.engine.api.run_mission`` (a real sandbox process each) and prints:

- start: ``run_mission`` called -> the mission's first log line arrives (p50/p99), and -> returned,
  for the first mission of a process, for missions arriving at an idle worker (a spare sandbox
  ready) and back to back;
- local DSL call (``distance(p, q)``, no fleet): per call in the sandbox vs. the same function called
  directly in this process; the difference is RestrictedPython's guards and the trace hooks;
- statement: ``n = n + 1`` in the sandbox vs. plain ``exec`` (the trace hook before each statement);
- fleet DSL call (``d.battery``): per call in the sandbox (a request over the pipe, answered from
  Redis by the supervisor) vs. ``FleetClient.drone()`` called directly; the difference is the
  sandbox's overhead per DSL call that needs the fleet. Needs the real bridge and a drone: the bench
  starts ``manage.py fleet_bridge`` on a private Redis database and a ROS 2 node publishing one
  drone's telemetry at 5 Hz;
- cancel: ``MissionControl.cancel()`` -> ``run_mission`` returned, for a sleeping mission, a busy
  loop (stopped at its next statement) and code with no statement to stop at (killed).

    .venv/bin/python bench/bench_sandbox.py [--runs 20] [--calls 2000]

Not a test: it asserts nothing, it prints figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import bench_keystore, bridge_env, migrate, percentile, ros_bench_session, start_bridge

REDIS_DB = 13
DRONE = "bench01"


class Recorder:
    """Keeps log lines with the time (this process's monotonic clock) each one arrived."""

    def __init__(self) -> None:
        self.lines: list[tuple[float, str, int]] = []
        self.first_line = threading.Event()

    def status(self, status: Any, **kwargs: Any) -> None: ...

    def log(self, text: str, *, at_ms: int, subroutine: str) -> None:
        self.lines.append((time.monotonic(), text, at_ms))
        self.first_line.set()

    def trace(self, **kwargs: Any) -> None: ...

    def drones(self, **kwargs: Any) -> None: ...

    def plugins(self, plugins: Any) -> None: ...


def mission(source: str, fleet: Any, limits: dict[str, Any] | None = None) -> tuple[Recorder, Any, float]:
    from missions.engine.api import Limits, MissionControl, MissionSpec, run_mission
    from plugins.registry import PluginRegistry

    rec, control = Recorder(), MissionControl()
    spec = MissionSpec(f"bench-{uuid.uuid4().hex[:8]}", "bench", source, limits=Limits(**(limits or {})))
    started = time.monotonic()
    outcome = run_mission(spec, fleet, rec, control, plugins=PluginRegistry())
    return rec, outcome, started


def ms(seconds: float) -> float:
    return round(seconds * 1000, 2)


def bench_start(fleet: Any, runs: int) -> dict[str, float]:
    """The first mission of a process (no spare sandbox yet: an interpreter starts for it), then
    missions arriving at an idle worker (a spare is ready), then back to back (the spare started
    for the previous one may still be starting)."""
    from missions.engine.api import warm_up

    rec, _, started = mission('log("up")\n', fleet)
    results = {"cold_first_log_ms": ms(rec.lines[0][0] - started)}
    warm_up()
    for name, pause_s in (("idle", 1.0), ("back_to_back", 0.0)):
        first, total = [], []
        for _ in range(runs):
            time.sleep(pause_s)
            rec, _, started = mission('log("up")\n', fleet)
            first.append(rec.lines[0][0] - started)
            total.append(time.monotonic() - started)
        results[f"{name}_first_log_p50_ms"] = ms(percentile(first, 0.5))
        results[f"{name}_first_log_p99_ms"] = ms(percentile(first, 0.99))
        results[f"{name}_run_p50_ms"] = ms(percentile(total, 0.5))
    return results


def span_us(rec: Recorder, calls: int) -> float:
    """Per call, from the mission's own 'start' and 'end' log stamps (its clock, in ms)."""
    start = next(at for _, text, at in rec.lines if text == "start")
    end = next(at for _, text, at in rec.lines if text == "end")
    return (end - start) * 1000 / calls


def versus(rec: Recorder, calls: int, direct: Any, digits: int) -> dict[str, float]:
    """Per call in the sandbox (``rec``'s mission) against ``direct()`` doing the same ``calls``
    times in this process."""
    started = time.perf_counter()
    direct()
    plain = (time.perf_counter() - started) * 1e6 / calls
    sandboxed = span_us(rec, calls)
    return {
        "sandbox_us": round(sandboxed, digits),
        "direct_us": round(plain, digits),
        "overhead_us": round(sandboxed - plain, digits),
    }


def bench_local(fleet: Any, calls: int) -> dict[str, float]:
    from missions.dsl.geo import distance, point

    source = f"p = point(40.0, -8.0)\nq = point(40.001, -8.001)\nlog('start')\nfor i in range({calls}):\n"
    source += "    distance(p, q)\nlog('end')\n"
    rec, _, _ = mission(source, fleet)
    p, q = point(40.0, -8.0), point(40.001, -8.001)
    return versus(rec, calls, lambda: [distance(p, q) for _ in range(calls)], 2)


def bench_statement(fleet: Any, count: int) -> dict[str, float]:
    rec, _, _ = mission(f"n = 0\nlog('start')\nwhile n < {count}:\n    n = n + 1\nlog('end')\n", fleet)
    plain = compile(f"n = 0\nwhile n < {count}:\n    n = n + 1\n", "<plain>", "exec")
    return versus(rec, count, lambda: exec(plain, {}), 3)


def bench_fleet_call(fleet: Any, calls: int) -> dict[str, float]:
    source = f"d = assign('{DRONE}')\nlog('start')\nfor i in range({calls}):\n    b = d.battery\nlog('end')\n"
    rec, outcome, _ = mission(source, fleet)
    if str(outcome.cause) != "success":
        raise RuntimeError(f"the fleet-call mission failed: {outcome}")
    return versus(rec, calls, lambda: [fleet.drone(DRONE) for _ in range(calls)], 1)


def bench_cancel(fleet: Any, runs: int) -> dict[str, float]:
    from missions.engine.api import Limits, MissionControl, MissionSpec, run_mission
    from plugins.registry import PluginRegistry

    results: dict[str, float] = {}
    registry = PluginRegistry()
    cases = {
        "sleeping": "log('up')\nsleep(600)\n",
        "busy_loop": "log('up')\nwhile True:\n    pass\n",
        "no_statement": "log('up')\nx = [i for i in range(10 ** 12)]\n",
    }
    for name, source in cases.items():
        took = []
        for _ in range(runs):
            rec, control = Recorder(), MissionControl()
            spec = MissionSpec(
                f"bench-{uuid.uuid4().hex[:8]}", "bench", source, limits=Limits(memory_mb=4096)
            )
            thread = threading.Thread(
                target=run_mission, args=(spec, fleet, rec, control), kwargs={"plugins": registry}
            )
            thread.start()
            rec.first_line.wait(30)
            cancelled = time.monotonic()
            control.cancel()
            thread.join(60)
            took.append(time.monotonic() - cancelled)
        results[f"{name}_p50_ms"] = ms(percentile(took, 0.5))
        results[f"{name}_max_ms"] = ms(max(took))
    return results


class Publisher:
    """A ROS 2 node publishing the telemetry of one drone at 5 Hz on the bridge's topic."""

    def __init__(self, topic: str):
        import rclpy
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from agent.protocol.keystore import Keystore
        from agent.protocol.signing import Signer
        from tests.ros_probe import fake_telemetry

        self._fake, self._String = fake_telemetry, String
        self._signer = Signer(Keystore(bench_keystore()).ensure_drone_key(DRONE)[0])
        self.node = rclpy.create_node(f"bench_sandbox_{uuid.uuid4().hex[:6]}")
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
        self.pub = self.node.create_publisher(String, topic, qos)
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            message = self._fake(DRONE, 40.0, -8.0)
            message.update({"armed": False, "landed_state": "on_ground", "flight_mode": "ready"})
            self.pub.publish(self._String(data=self._signer.seal("telemetry", json.dumps(message))))
            time.sleep(0.2)

    def stop(self) -> None:
        self._running = False
        self._thread.join(2)
        self.node.destroy_node()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()

    with ros_bench_session() as base_url:
        results = run_all(base_url.rsplit("/", 1)[0] + f"/{REDIS_DB}", args.runs, args.calls)
    print(json.dumps(results, indent=1))


def run_all(redis_url: str, runs: int, calls: int) -> dict[str, Any]:
    import rclpy
    import redis

    from fleet.client import FleetClient
    from fleet.domain.settings import FleetSettings

    rclpy.init()
    client = redis.Redis.from_url(redis_url)
    client.flushdb()
    fleet = FleetClient(redis_url, settings=FleetSettings(drone_timeout_ms=60_000))
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="bench-sandbox-") as tmp:
        env = bridge_env(os.environ, redis_url, f"sqlite:///{tmp}/db.sqlite3")
        migrate(env)
        bridge = start_bridge(env, Path(tmp) / "bridge.log", client)
        publisher = Publisher(env["FLEETDECK_TOPIC_TELEM"])
        try:
            while fleet.drone(DRONE) is None:
                time.sleep(0.1)
            results["start"] = bench_start(fleet, runs)
            print("start", results["start"], flush=True)
            results["local_dsl_call"] = bench_local(fleet, calls * 10)
            print("local DSL call (distance)", results["local_dsl_call"], flush=True)
            results["statement"] = bench_statement(fleet, calls * 100)
            print("statement (n = n + 1)", results["statement"], flush=True)
            results["fleet_dsl_call"] = bench_fleet_call(fleet, calls)
            print("fleet DSL call (d.battery)", results["fleet_dsl_call"], flush=True)
            results["cancel"] = bench_cancel(fleet, max(3, runs // 4))
            print("cancel", results["cancel"], flush=True)
        finally:
            publisher.stop()
            bridge.stop()
    print(f"load average {os.getloadavg()[0]:.2f}")
    client.flushdb()
    rclpy.shutdown()
    return results


if __name__ == "__main__":
    main()
