"""End-to-end benchmark of the ground station (not a test): ROS 2 publish -> bridge -> Redis ->
daphne -> websocket, and the command path through the REST API.

    .venv/bin/python bench/bench_ground.py [--drones 10,100,500,1000] [--seconds 20] [--clients 3]

For each N it starts, from scratch, the real ``manage.py fleet_bridge`` and a real daphne serving
``webapp.asgi:application`` (private ROS 2 topics and domain, the bench's own SQLite database, a
private Redis unless ``REDIS_URL`` is set), connects ``--clients`` websocket clients with an API
token (one separate process, so their work does not disturb the timing of the rest), then runs
``bench/load_telemetry.py`` publishing N synthetic drones at 5 Hz. Each telemetry message carries
``sentNs`` (wall clock at publish) and ``seq`` (per drone); each client notes, per delivered sample,
the latency and the sample's sequence number. Per client and drone, a published sample is
*delivered*, *coalesced* (not delivered, but a later sample of that drone was: the 5 Hz per-drone
limit replaced it) or *lost* (neither). The bridge's ``fd:bridge:counters`` say what it received,
wrote and dropped; the clients count ``dropped`` notices.

Meanwhile the bench's main thread sends ``arm`` to drone ``load0000`` every 100 ms with ``POST
/api/drones/load0000/cmd?wait=start`` (operator token, keep-alive connection); the load
generator's node answers each command at once with a ``success`` status and reports when the
command arrived and when it published the status. Two legs: POST sent -> command on ROS 2, and
status published -> the HTTP answer carrying it.

CPU figures are psutil's, over the publishing window, in % of one core. Prints one line per N and a
JSON dump of everything at the end (``--json FILE`` also writes it).
"""

from __future__ import annotations

import argparse
import http.client
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import threading
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (
    ROOT,
    CpuMeter,
    TelemetryProbe,
    bridge_env,
    create_user,
    free_port,
    migrate,
    percentile,
    print_results,
    redis_server_pid,
    ros_bench_session,
    start_bridge,
    start_daphne,
    start_gunicorn,
    wake_up_lateness,
)

PREFIX = "load"
#: Run the web server and the bridge as deployed (docs/deployment.md), not as a laptop run: DEBUG off
#: (no per-query bookkeeping, no debug pages), quiet logs, and persistent database connections
#: where threads live long (PERSISTENT_DB).
DEPLOYED = {"DEBUG": "0", "SECRET_KEY": "bench-only-" + os.urandom(16).hex(), "ALLOWED_HOSTS": "127.0.0.1",
            "LOG_LEVEL": "WARNING"}  # fmt: skip
#: For processes whose threads live long (the bridge, gunicorn's gthread workers; not daphne, whose
#: requests each get a thread of their own): keep each thread's database connection.
PERSISTENT_DB = {"DATABASE_CONN_MAX_AGE": "60"}
CMD_DRONE = f"{PREFIX}0000"


# -- websocket clients (a child process) ----------------------------------------------------------


def _client_main(port: int, token: str, clients: int, *, ready: Any, stop: Any, out: Any) -> None:
    """Run ``clients`` websocket clients until ``stop`` is set and no telemetry came for 2 s; send
    back, per client, the latencies (ns) and per drone (delivered, max seq, duplicates)."""
    import asyncio

    from autobahn.asyncio.websocket import WebSocketClientFactory, WebSocketClientProtocol

    stats: list[dict[str, Any]] = []
    last_telemetry = [time.monotonic()]

    class Client(WebSocketClientProtocol):
        def onOpen(self) -> None:
            self.stat = {"lat": array("q"), "sent": array("q"), "seqs": {}, "frames": 0, "events": 0,
                         "dropped": 0, "snapshots": 0, "closed": None}  # fmt: skip
            stats.append(self.stat)

        def onMessage(self, payload: bytes, isBinary: bool) -> None:
            now = time.time_ns()
            frame = json.loads(payload)
            kind = frame.get("type")
            if kind == "telemetry":
                last_telemetry[0] = time.monotonic()
                self.stat["frames"] += 1
                lat, sent, seqs = self.stat["lat"], self.stat["sent"], self.stat["seqs"]
                for drone_id, message in frame["drones"].items():
                    lat.append(now - message["sentNs"])
                    sent.append(message["sentNs"])
                    seen = seqs.get(drone_id)
                    if seen is None:
                        seen = seqs[drone_id] = set()
                    seen.add(message["seq"])
            elif kind == "events":
                self.stat["events"] += len(frame["events"])
            elif kind == "dropped":
                self.stat["dropped"] += frame["count"]
            elif kind == "snapshot":
                self.stat["snapshots"] += 1

        def onClose(self, wasClean: bool, code: int | None, reason: str | None) -> None:
            if hasattr(self, "stat"):
                self.stat["closed"] = code

    async def run() -> None:
        factory = WebSocketClientFactory(
            f"ws://127.0.0.1:{port}/ws/fleet", protocols=["fleetdeck", f"token.{token}"]
        )
        factory.protocol = Client
        loop = asyncio.get_running_loop()
        for _ in range(clients):
            await loop.create_connection(factory, "127.0.0.1", port)
        while sum(s["snapshots"] for s in stats) < clients:
            await asyncio.sleep(0.05)
        ready.set()
        while not stop.is_set() or time.monotonic() - last_telemetry[0] < 2.0:
            await asyncio.sleep(0.1)

    asyncio.run(run())
    result = []
    for stat in stats:
        drones = {d: (len(s), max(s)) for d, s in stat["seqs"].items()}
        result.append({**{k: v for k, v in stat.items() if k != "seqs"}, "drones": drones})
    out.send(result)
    out.close()


# -- the command path (this process) ---------------------------------------------------------------


class CommandProber(threading.Thread):
    """Sends ``arm`` to :data:`CMD_DRONE` through the API every ``interval_s`` until ``stop_at``;
    records per cmdId when the POST went out and when its answer came back (wall clock ns)."""

    def __init__(self, port: int, token: str, stop_at: float, interval_s: float):
        super().__init__(daemon=True)
        self._port, self._token = port, token
        self._stop_at, self._interval = stop_at, interval_s
        self.sent: dict[str, tuple[int, int]] = {}
        self.failures: list[str] = []

    def _request(
        self, conn: http.client.HTTPConnection, method: str, path: str, body: bytes | None
    ) -> tuple[int, bytes]:
        headers = {"Authorization": f"Token {self._token}", "Content-Type": "application/json"}
        conn.request(method, path, body=body, headers=headers)
        response = conn.getresponse()
        return response.status, response.read()

    def run(self) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self._port, timeout=10)
        while time.monotonic() < self._stop_at:  # the drone is registered by its first message
            if self._request(conn, "GET", f"/api/drones/{CMD_DRONE}", None)[0] == 200:
                break
            time.sleep(0.1)
        body = json.dumps({"mode": "action", "cmd": "arm"}).encode()
        path = f"/api/drones/{CMD_DRONE}/cmd?wait=start&timeout=5"
        while time.monotonic() < self._stop_at:
            started = time.time_ns()
            try:
                status, raw = self._request(conn, "POST", path, body)
            except (OSError, http.client.HTTPException) as exc:
                self.failures.append(repr(exc))
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", self._port, timeout=10)
                continue
            done = time.time_ns()
            answer = json.loads(raw) if raw else {}
            if status != 200 or not answer.get("status"):
                self.failures.append(f"{status}: {raw[:200]!r}")
            else:
                self.sent[answer["cmdId"]] = (started, done)
            time.sleep(max(0.0, self._interval - (time.time_ns() - started) / 1e9))
        conn.close()


# -- where the time goes: publish -> Redis for a few drones (this process) ---------------------------


# -- one run ----------------------------------------------------------------------------------------


def _clear(client: Any) -> None:
    """Forget the previous run's fleet (only the ``fd:`` keys: REDIS_URL may be shared)."""
    names = list(client.scan_iter("fd:*", count=1000))
    for start in range(0, len(names), 500):
        client.delete(*names[start : start + 500])


def _published_per_drone(total: int, drones: int) -> list[int]:
    return [total // drones + (1 if i < total % drones else 0) for i in range(drones)]


def warm_up_s(args: argparse.Namespace) -> float:
    """The start of a run left out of the steady-state figures: the generator matching, and the
    bridge registering every drone (a record, an event and a log line each) at once."""
    return min(3.0, args.seconds / 4)


def ms(values_ns: Any, q: float) -> float:
    return round(percentile(values_ns, q) / 1e6, 2)


@dataclass
class Setup:
    """What every run shares: the Redis and database of the benchmark, the operator's token."""

    args: argparse.Namespace
    redis_url: str
    database_url: str
    token: str
    work: Path


@dataclass
class Measured:
    """What one run collected, for :func:`summarise`."""

    published: dict[str, Any] = field(default_factory=dict)
    per_client: list[dict[str, Any]] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)
    meters: dict[str, CpuMeter] = field(default_factory=dict)
    machine_cpu: float = float("nan")
    prober: CommandProber | None = None
    probe: TelemetryProbe | None = None


class Clients:
    """The websocket clients' process: started, then :meth:`wait_ready`, then :meth:`collect`."""

    def __init__(self, port: int, token: str, clients: int):
        ctx = multiprocessing.get_context("spawn")
        self._ready, self._stop = ctx.Event(), ctx.Event()
        self._receive, send = ctx.Pipe(duplex=False)
        kwargs = {"ready": self._ready, "stop": self._stop, "out": send}
        self.proc = ctx.Process(target=_client_main, args=(port, token, clients), kwargs=kwargs)
        self.proc.start()

    def wait_ready(self, timeout_s: float = 30.0) -> None:
        if not self._ready.wait(timeout_s):
            raise RuntimeError("the websocket clients did not connect")

    def collect(self, timeout_s: float = 60.0) -> list[dict[str, Any]]:
        self._stop.set()
        if not self._receive.poll(timeout_s):
            raise RuntimeError("the websocket clients sent no result")
        result = self._receive.recv()
        self.proc.join(10)
        return result

    def close(self) -> None:
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(5)


def _load_argv(n: int, seconds: float, env: dict[str, str]) -> list[str]:
    return [sys.executable, "bench/load_telemetry.py", "-n", str(n), "--seconds", str(seconds),
            "--prefix", PREFIX, "--topic", env["FLEETDECK_TOPIC_TELEM"],
            "--cmd-topic", env["FLEETDECK_TOPIC_CMD"], "--status-topic", env["FLEETDECK_TOPIC_STATUS"],
            "--linger-s", "1.5"]  # fmt: skip


def _measure(n: int, setup: Setup, env: dict[str, str], api_port: int, pids: dict[str, int]) -> Measured:
    """Publish, probe and meter while the bridge, daphne and the clients run."""
    args, got = setup.args, Measured()
    # Only drones load0000-load0009 (50 msg/s: next to nothing): the bridge's share of the latency.
    got.probe = TelemetryProbe(setup.redis_url, f"fd:telem:{PREFIX}000?")
    got.probe.start()
    gen = subprocess.Popen(
        _load_argv(n, args.seconds, env), cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        got.meters = {name: CpuMeter(pid) for name, pid in {**pids, "load_generator": gen.pid}.items()}
        started = time.monotonic()
        got.prober = CommandProber(api_port, setup.token, started + args.seconds, args.cmd_interval)
        got.prober.start()
        # CPU over the steady state only: the generator needs ~1-2 s to start and match, then
        # publishes for --seconds (then waits for acks and lingers).
        time.sleep(warm_up_s(args))
        for meter in got.meters.values():
            meter.start()
        psutil.cpu_percent()
        time.sleep(max(0.0, started + args.seconds - time.monotonic()))
        got.machine_cpu = psutil.cpu_percent()
        for meter in got.meters.values():
            meter.stop()
        out, _ = gen.communicate(timeout=120)
        got.prober.join(15)
        if gen.returncode != 0:
            raise RuntimeError(f"load generator failed with {gen.returncode}")
        got.published = json.loads(out.strip().splitlines()[-1])
    finally:
        if gen.poll() is None:
            gen.kill()
            gen.wait(5)
    return got


def run_one(n: int, setup: Setup) -> dict[str, Any]:
    import redis

    idle_lateness = wake_up_lateness()  # before anything of this row runs
    client = redis.Redis.from_url(setup.redis_url, decode_responses=True)
    _clear(client)
    env = {**bridge_env(os.environ, setup.redis_url, setup.database_url), **DEPLOYED}
    bridge = start_bridge({**env, **PERSISTENT_DB}, setup.work / f"bridge-{n}.log", client)
    port = free_port("tcp")
    daphne = api_server = clients = None
    try:
        daphne = start_daphne(env, port, setup.work / f"daphne-{n}.log")
        pids = {"bridge": bridge.pid, "daphne": daphne.pid}
        api_port = port
        if setup.args.api_server != "same":
            api_port = free_port("tcp")
            log_path = setup.work / f"api-{n}.log"
            if setup.args.api_server == "gunicorn":
                api_server = start_gunicorn({**env, **PERSISTENT_DB}, api_port, log_path)
            else:
                api_server = start_daphne(env, api_port, log_path)
            pids["api"] = api_server.pid
        clients = Clients(port, setup.token, setup.args.clients)
        clients.wait_ready()
        pids["clients"] = clients.proc.pid
        redis_pid = redis_server_pid(setup.redis_url)
        if redis_pid is not None:
            pids["redis"] = redis_pid
        got = _measure(n, setup, env, api_port, pids)
        got.per_client = clients.collect()
        got.probe.stop()
        time.sleep(1.2)  # one counter flush of the bridge
        got.counters = {k: int(v) for k, v in client.hgetall("fd:bridge:counters").items()}
    finally:
        if clients is not None:
            clients.close()
        for web in (daphne, api_server):
            if web is not None:
                web.stop()
        bridge.stop()
    return {**summarise(n, setup.args, got), "idle_wake_up_late_ms": idle_lateness}


def summarise(n: int, args: argparse.Namespace, got: Measured) -> dict[str, Any]:
    published, per_client, counters, prober = got.published, got.per_client, got.counters, got.prober
    expected = _published_per_drone(published["published"], n)
    ids = [f"{PREFIX}{i:04d}" for i in range(n)]
    delivered = coalesced = lost = dropped = frames = 0
    latencies: array[int] = array("q")
    sent_at: array[int] = array("q")
    for stat in per_client:
        latencies.extend(stat["lat"])
        sent_at.extend(stat["sent"])
        dropped += stat["dropped"]
        frames += stat["frames"]
        for drone_id, count in zip(ids, expected, strict=True):
            seen, max_seq = stat["drones"].get(drone_id, (0, -1))
            delivered += seen
            coalesced += max_seq + 1 - seen
            lost += count - (max_seq + 1)
    commands = published.get("commands", {})
    to_agent, to_api, to_queue, queue_to_agent = [], [], [], []
    for cmd_id, (sent, answered) in prober.sent.items():
        if cmd_id in commands:
            arrived, status_at, queued = commands[cmd_id]
            to_agent.append(arrived - sent)
            to_api.append(answered - status_at)
            to_queue.append(queued - sent)
            queue_to_agent.append(arrived - queued)
    clients = len(per_client)
    return {
        "drones": n,
        "clients": clients,
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "machine_cpu_pct": round(got.machine_cpu, 1),
        "published": published["published"],
        "publish_rate": published["rate"],
        "publisher_max_behind_s": published["max_behind_s"],
        "all_acked": published["all_acked"],
        "bridge_received": counters.get("received.telemetry", 0),
        "bridge_written": counters.get("written.telemetry", 0),
        "bridge_dropped": {k: v for k, v in counters.items() if k.startswith("dropped.")},
        "ws_samples_expected": published["published"] * clients,
        "ws_delivered": delivered,
        "ws_coalesced": coalesced,
        "ws_lost": lost,
        "ws_dropped_notices": dropped,
        "ws_frames_per_s_per_client": round(frames / clients / args.seconds, 1) if clients else 0,
        "ws_closed": [s["closed"] for s in per_client if s["closed"] is not None],
        "p50_ms": ms(latencies, 0.50),
        "p99_ms": ms(latencies, 0.99),
        "max_ms": ms(latencies, 1.0),
        **_steady(latencies, sent_at, warm_up_s(args)),
        "pub_to_redis_p50_ms": ms(got.probe.latencies, 0.50),
        "pub_to_redis_p99_ms": ms(got.probe.latencies, 0.99),
        "cpu_pct": {name: round(m.percent, 1) for name, m in got.meters.items()},
        "commands": len(to_agent),
        "command_failures": len(prober.failures) + len(prober.sent) - len(to_agent),
        "command_failure_examples": prober.failures[:3],
        "cmd_post_to_agent_p50_ms": ms(to_agent, 0.50),
        "cmd_post_to_agent_p99_ms": ms(to_agent, 0.99),
        # The two legs of POST -> agent, split where the API queues the command (ms resolution).
        "cmd_post_to_queued_p50_ms": ms(to_queue, 0.50),
        "cmd_post_to_queued_p99_ms": ms(to_queue, 0.99),
        "cmd_queued_to_agent_p50_ms": ms(queue_to_agent, 0.50),
        "cmd_queued_to_agent_p99_ms": ms(queue_to_agent, 0.99),
        "status_to_api_p50_ms": ms(to_api, 0.50),
        "status_to_api_p99_ms": ms(to_api, 0.99),
    }


def _steady(latencies: array[int], sent_at: array[int], warm_up_s: float) -> dict[str, Any]:
    """Publish -> websocket of the samples published after the warm-up, and the worst latency of
    each second of the run (by publish time): where the tail comes from."""
    if not sent_at:
        return {"steady_p50_ms": None, "steady_p99_ms": None, "worst_per_s_ms": []}
    start = min(sent_at)
    cut = start + int(warm_up_s * 1e9)
    steady = array("q", (lat for lat, sent in zip(latencies, sent_at, strict=True) if sent >= cut))
    worst: dict[int, int] = {}
    for lat, sent in zip(latencies, sent_at, strict=True):
        second = (sent - start) // 1_000_000_000
        worst[second] = max(worst.get(second, 0), lat)
    return {
        "steady_p50_ms": ms(steady, 0.50) if steady else None,
        "steady_p99_ms": ms(steady, 0.99) if steady else None,
        "worst_per_s_ms": [round(worst.get(s, 0) / 1e6) for s in range(max(worst) + 1)],
    }


def _line(row: dict[str, Any]) -> str:
    cpu = row["cpu_pct"]
    api_cpu = f"API server {cpu['api']}% " if "api" in cpu else ""
    idle = row["idle_wake_up_late_ms"]
    return (
        f"N={row['drones']:>4} load={row['load_avg_1m']:<5} idle wake-up late p99/p99.9/max="
        f"{idle['p99']}/{idle['p99.9']}/{idle['max']} ms | published={row['published']} "
        f"bridge rx/wr={row['bridge_received']}/{row['bridge_written']} drops={row['bridge_dropped'] or 0} | "
        f"ws delivered/coalesced/lost={row['ws_delivered']}/{row['ws_coalesced']}/{row['ws_lost']} "
        f"(of {row['ws_samples_expected']}) dropped={row['ws_dropped_notices']} | "
        f"pub->ws p50/p99/max={row['p50_ms']}/{row['p99_ms']}/{row['max_ms']} ms "
        f"(after warm-up p50/p99 {row['steady_p50_ms']}/{row['steady_p99_ms']}) "
        f"(pub->Redis p50/p99 {row['pub_to_redis_p50_ms']}/{row['pub_to_redis_p99_ms']}) | "
        f"CPU bridge {cpu['bridge']}% daphne {cpu['daphne']}% "
        f"{api_cpu}redis {cpu.get('redis', '?')}% clients {cpu['clients']}% "
        f"gen {cpu['load_generator']}% machine {row['machine_cpu_pct']}% of both cores | "
        f"{row['commands']} cmds ({row['command_failures']} failed): POST->agent p50/p99="
        f"{row['cmd_post_to_agent_p50_ms']}/{row['cmd_post_to_agent_p99_ms']} ms (to queue "
        f"{row['cmd_post_to_queued_p50_ms']}/{row['cmd_post_to_queued_p99_ms']}, queue to agent "
        f"{row['cmd_queued_to_agent_p50_ms']}/{row['cmd_queued_to_agent_p99_ms']}), status->API "
        f"{row['status_to_api_p50_ms']}/{row['status_to_api_p99_ms']} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", default="10,100,500,1000")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--clients", type=int, default=3)
    parser.add_argument("--cmd-interval", type=float, default=0.1, help="seconds between commands")
    parser.add_argument(
        "--api-server",
        choices=("same", "daphne", "gunicorn"),
        default="same",
        help="where the commands go: the websockets' daphne (same), or a web process of their own, "
        "daphne (ASGI) or gunicorn (WSGI) as docs/deployment.md deploys",
    )
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args()

    with ros_bench_session() as redis_url, tempfile.TemporaryDirectory(prefix="bench-ground-") as tmp:
        work = Path(tmp)
        database_url = f"sqlite:///{work / 'db.sqlite3'}"
        db_env = {**os.environ, "DATABASE_URL": database_url, "REDIS_URL": redis_url}
        migrate(db_env)
        token = create_user(db_env, "bench", "operator")
        results = []
        for n in (int(x) for x in args.drones.split(",")):
            row = run_one(n, Setup(args, redis_url, database_url, token, work))
            results.append(row)
            print(_line(row), flush=True)
        print_results(results, args.json)


if __name__ == "__main__":
    main()
