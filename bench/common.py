"""What the benchmarks share: the real processes they start (bridge, daphne), their environment,
a viewer/operator token, CPU meters and percentiles. Not a test helper: nothing here asserts.

Every child gets its configuration through the environment (``REDIS_URL``, ``DATABASE_URL``, private
ROS 2 topics), so a benchmark never touches the developer's database or another run's topics.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
import uuid
from array import array
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import psutil

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tests.isolation import free_port  # noqa: E402

__all__ = [
    "ROOT",
    "Child",
    "CpuMeter",
    "TelemetryProbe",
    "bridge_env",
    "create_user",
    "free_port",
    "migrate",
    "percentile",
    "print_results",
    "redis_server_pid",
    "ros_bench_session",
    "start_bridge",
    "start_daphne",
    "start_gunicorn",
    "wait_redis_key",
    "wake_up_lateness",
]  # fmt: skip

PYTHON = sys.executable


def percentile(values: Iterable[float], q: float) -> float:
    """The ``q`` quantile (0..1) by rank, NaN when there is nothing."""
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def wake_up_lateness(seconds: float = 2.0, sleep_s: float = 0.001) -> dict[str, float]:
    """How late a thread sleeping ``sleep_s`` wakes up, over ``seconds`` (ms: p50, p99, p99.9,
    max). Measured with nothing else of the benchmark running, it is the machine's own floor: on a
    shared virtual machine the vCPU is sometimes not scheduled for tens of ms, and every latency
    figure of the run includes such pauses. Without it a slow run cannot be told from slow code."""
    late: list[float] = []
    end = time.perf_counter() + seconds
    while (started := time.perf_counter()) < end:
        time.sleep(sleep_s)
        late.append((time.perf_counter() - started - sleep_s) * 1000)
    return {f"p{q * 100:g}": round(percentile(late, q), 2) for q in (0.5, 0.99, 0.999)} | {
        "max": round(max(late), 2)
    }


@contextlib.contextmanager
def ros_bench_session() -> Iterator[str]:
    """A benchmark's ROS 2 domain of its own, discovery kept on this host, and a Redis (``REDIS_URL``
    or a private one); yields the Redis URL and prints the machine's state once."""
    from agent.ros_env import apply_defaults
    from tests.isolation import claim_ros_domain
    from webapp.redis_server import ensure_redis

    apply_defaults()
    claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        redis_url = ensure_redis()
        print(f"ROS_DOMAIN_ID={claim.domain_id}, Redis {redis_url}, {os.cpu_count()} CPUs, "
              f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)  # fmt: skip
        yield redis_url
    finally:
        claim.release()


def print_results(results: list[dict[str, Any]], path: Path | None) -> None:
    """The rows as JSON on stdout, and in ``path`` when given."""
    text = json.dumps(results, indent=1)
    print(text)
    if path is not None:
        path.write_text(text + "\n")


@functools.cache
def bench_keystore() -> Path:
    """A keystore of this benchmark run (agent/protocol/keystore.py): the bridge's, and where the
    load generator finds (and creates) its synthetic drones' keys."""
    root = Path(tempfile.mkdtemp(prefix="fleetdeck-bench-keys-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    return root


def bridge_env(base_env: Mapping[str, str], redis_url: str, database_url: str) -> dict[str, str]:
    """Environment for the bridge and the web server: private topics under a random prefix (the
    ``FLEETDECK_TOPIC_*`` settings), the bench's Redis, database and keystore, a drone timeout long
    enough that a loaded machine never times a synthetic drone out."""
    base = f"/bench{uuid.uuid4().hex[:6]}"
    return {
        **base_env,
        "FLEETDECK_KEYSTORE": str(bench_keystore()),
        "REDIS_URL": redis_url,
        "DATABASE_URL": database_url,
        "FLEETDECK_TOPIC_TELEM": f"{base}/telem",
        "FLEETDECK_TOPIC_STATUS": f"{base}/status",
        "FLEETDECK_TOPIC_SENSORS": f"{base}/sensors",
        "FLEETDECK_TOPIC_CMD": f"{base}/cmd",
        "FLEETDECK_TOPIC_HEARTBEAT": f"{base}/heartbeat",
        "FLEETDECK_DRONE_TIMEOUT_MS": "60000",
    }


def migrate(env: Mapping[str, str]) -> None:
    subprocess.run([PYTHON, "manage.py", "migrate", "-v", "0"], cwd=ROOT, env=dict(env), check=True)


def create_user(env: Mapping[str, str], username: str, role: str) -> str:
    """Create (or reset) ``username`` with ``role`` in the env's database; returns its API token."""
    out = subprocess.run(
        [PYTHON, "manage.py", "create_operator", username, "--role", role, "--password", "bench-pw-1",
         "--token"],
        cwd=ROOT, env=dict(env), check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    found = re.search(rf"API token of '{re.escape(username)}': (\w+)", out)
    if found is None:
        raise RuntimeError(f"create_operator printed no token: {out!r}")
    return found.group(1)


class Child:
    """A child process with its output in a log file; :meth:`stop` terminates it, then kills it."""

    def __init__(self, argv: list[str], env: Mapping[str, str], log_path: Path):
        self.log_path = log_path
        self._log: IO[str] = log_path.open("w")
        self.proc = subprocess.Popen(
            argv, cwd=ROOT, env=dict(env), stdout=self._log, stderr=subprocess.STDOUT
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 30.0) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()


def redis_server_pid(redis_url: str) -> int | None:
    """The pid of the Redis server listening on the URL's port on this machine (None: not local)."""
    port = urllib.parse.urlsplit(redis_url).port or 6379
    for conn in psutil.net_connections("tcp"):
        if conn.status == psutil.CONN_LISTEN and conn.laddr.port == port and conn.pid:
            return conn.pid
    return None


def wait_redis_key(client: Any, key: str, child: Child, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not client.exists(key):
        if not child.alive() or time.monotonic() > deadline:
            raise RuntimeError(f"{key} never appeared; see {child.log_path}")
        time.sleep(0.1)


def start_bridge(env: Mapping[str, str], log_path: Path, client: Any) -> Child:
    """``manage.py fleet_bridge``, returned once it has announced itself alive in Redis."""
    bridge = Child([PYTHON, "manage.py", "fleet_bridge"], env, log_path)
    try:
        wait_redis_key(client, "fd:bridge:alive", bridge)
    except BaseException:
        bridge.stop()
        raise
    return bridge


def start_daphne(env: Mapping[str, str], port: int, log_path: Path) -> Child:
    """daphne serving ``webapp.asgi:application`` on 127.0.0.1:``port``, returned once /healthz answers."""
    argv = [PYTHON, "-m", "daphne", "-v", "0", "-b", "127.0.0.1", "-p", str(port), "webapp.asgi:application"]
    return _start_web(argv, env, port, log_path)


def start_gunicorn(env: Mapping[str, str], port: int, log_path: Path, threads: int = 16) -> Child:
    """gunicorn serving ``webapp.wsgi:application`` (one threaded worker: HTTP only, no websockets)
    on 127.0.0.1:``port``, returned once /healthz answers."""
    argv = [PYTHON, "-m", "gunicorn", "-b", f"127.0.0.1:{port}", "-k", "gthread", "--threads", str(threads),
            "-w", "1", "--log-level", "warning", "webapp.wsgi:application"]  # fmt: skip
    return _start_web(argv, env, port, log_path)


def _start_web(
    argv: list[str], env: Mapping[str, str], port: int, log_path: Path, timeout_s: float = 30.0
) -> Child:
    server = Child(argv, env, log_path)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1).close()
            return server
        except OSError:
            if time.monotonic() > deadline or not server.alive():
                server.stop()
                raise RuntimeError(f"{argv[2]} did not start; see {log_path}") from None
            time.sleep(0.2)


class TelemetryProbe(threading.Thread):
    """Subscribes to the per-drone telemetry channels matching ``pattern`` and records, for each
    message, the publish -> Redis subscriber latency from the publisher's ``sentNs`` stamp."""

    def __init__(self, redis_url: str, pattern: str = "fd:telem:*"):
        import redis

        super().__init__(daemon=True)
        self._pubsub = redis.Redis.from_url(redis_url).pubsub(ignore_subscribe_messages=True)
        self._pubsub.psubscribe(pattern)
        self.latencies: array[int] = array("q")
        self.count = 0
        self._running = True

    def run(self) -> None:
        while self._running:
            message = self._pubsub.get_message(timeout=0.1)
            if message is None or message["type"] != "pmessage":
                continue
            now = time.time_ns()
            self.count += 1
            data = message["data"]
            start = data.find(b'"sentNs":')
            if start >= 0:
                self.latencies.append(now - int(data[start + 9 : data.find(b",", start)]))

    def stop(self) -> None:
        self._running = False
        self.join(2)
        self._pubsub.close()


class CpuMeter:
    """CPU time of one process (all its threads, and its child processes: gunicorn's worker)
    between :meth:`start` and :meth:`stop`, as % of one core."""

    def __init__(self, pid: int):
        self._proc = psutil.Process(pid)
        self._cpu0 = self._wall0 = 0.0
        self.percent = float("nan")

    @staticmethod
    def _cpu(proc: psutil.Process) -> float:
        total = 0.0
        for member in (proc, *proc.children(recursive=True)):
            try:
                times = member.cpu_times()
            except psutil.NoSuchProcess:
                continue
            total += times.user + times.system
        return total

    def start(self) -> CpuMeter:
        self._cpu0, self._wall0 = self._cpu(self._proc), time.monotonic()
        return self

    def stop(self) -> float:
        cpu, wall = self._cpu(self._proc), time.monotonic()
        self.percent = 100.0 * (cpu - self._cpu0) / max(1e-9, wall - self._wall0)
        return self.percent
