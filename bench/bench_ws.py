"""Live-push benchmark (not a test): publish→websocket latency through a real daphne.

``python bench/bench_ws.py -n 1000 -m 4 --duration 20``

N synthetic drones publish telemetry at 5 Hz on ``fd:telem:<id>`` and ``fd:telem-batch`` exactly
as the bridge's Redis writer does (pipelined PUBLISHes, one pipeline per 10 ms tick, drones spread
evenly over the period), from a separate process. M websocket clients (autobahn, one asyncio
process) connect to a daphne serving ``webapp.asgi:application`` with a viewer token. Each
telemetry message carries its publish time; a client notes when each drone's sample arrives.
Reports p50/p99/max latency, samples delivered per client against those published, ``dropped``
notices, and the CPU of daphne.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import redis

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import CpuMeter, create_user, free_port, migrate, percentile, start_daphne

from fleet.bridge import batch as telemetry_batch
from fleet.bridge import keys
from webapp.redis_server import ensure_redis

TICK_S = 0.01


def telemetry(drone_id: str, sent_us: int) -> str:
    """A telemetry message shaped like the agent's (~600 bytes), with the bench's send time."""
    return json.dumps(
        {
            "droneId": drone_id,
            "timestamp": sent_us // 1000,
            "armed": True,
            "battery": {"remaining_percent": 0.87, "voltage": 15.9},
            "flight_mode": "offboard",
            "gpsInfo": {"fixType": "fix_3d", "satellites": 13},
            "heading": 92.5,
            "healthFail": [],
            "home": {"lat": 40.63349, "lon": -8.660815, "alt": 8.2},
            "landed_state": "in_air",
            "position": {"lat": 40.6335123, "lon": -8.6608011, "alt": 18.4, "relative_alt": 10.2},
            "speed": 3.1,
            "velocity": {"north": 1.2, "east": 2.8, "down": -0.1},
            "attitude": {"roll": 0.01, "pitch": -0.03, "yaw": 1.61},
            "benchSentUs": sent_us,
            "pad": "x" * 120,
        },
        separators=(",", ":"),
    )


def publisher(
    redis_url: str, drones: int, rate_hz: float, duration_s: float, counter: multiprocessing.Value
) -> None:
    client = redis.Redis.from_url(redis_url)
    ids = [f"bench{i:04d}" for i in range(drones)]
    period = 1.0 / rate_hz
    start = time.monotonic() + 0.05
    due = [start + period * i / drones for i in range(drones)]
    published = 0
    while True:
        now = time.monotonic()
        if now - start >= duration_s:
            break
        pipe = client.pipeline(transaction=False)
        messages = []
        for index, drone_id in enumerate(ids):
            if due[index] <= now:
                raw = telemetry(drone_id, time.time_ns() // 1000)
                pipe.publish(keys.telem_channel(drone_id), raw)
                messages.append((drone_id, raw))
                due[index] += period
        if messages:
            pipe.publish(keys.TELEMETRY_BATCH, telemetry_batch.encode(messages))
            pipe.execute()
            published += len(messages)
        time.sleep(max(0.0, TICK_S - (time.monotonic() - now)))
    counter.value = published


async def run_clients(port: int, token: str, clients: int, seconds: float, warmup_s: float) -> list[dict]:
    from autobahn.asyncio.websocket import WebSocketClientFactory, WebSocketClientProtocol

    stats: list[dict] = []
    begin = time.time() + warmup_s

    class Client(WebSocketClientProtocol):
        def onOpen(self) -> None:
            self.stat = {"latencies_ms": [], "samples": 0, "frames": 0, "dropped": 0, "events": 0}
            stats.append(self.stat)

        def onMessage(self, payload: bytes, isBinary: bool) -> None:
            now_us = time.time_ns() // 1000
            frame = json.loads(payload)
            if frame["type"] == "telemetry":
                if now_us / 1e6 < begin:
                    return
                self.stat["frames"] += 1
                for message in frame["drones"].values():
                    self.stat["samples"] += 1
                    self.stat["latencies_ms"].append((now_us - message["benchSentUs"]) / 1000)
            elif frame["type"] == "dropped":
                self.stat["dropped"] += frame["count"]

    factory = WebSocketClientFactory(
        f"ws://127.0.0.1:{port}/ws/fleet", protocols=["fleetdeck", f"token.{token}"]
    )
    factory.protocol = Client
    loop = asyncio.get_running_loop()
    for _ in range(clients):
        await loop.create_connection(factory, "127.0.0.1", port)
    await asyncio.sleep(seconds)
    return stats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--drones", type=int, default=100)
    parser.add_argument("-m", "--clients", type=int, default=4)
    parser.add_argument("--rate", type=float, default=5.0, help="publish rate per drone (Hz)")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of publishing")
    parser.add_argument("--warmup", type=float, default=3.0, help="seconds not counted at the start")
    args = parser.parse_args()

    redis_url = ensure_redis()
    work = Path(tempfile.mkdtemp(prefix="fleetdeck-bench-ws-"))
    env = dict(
        os.environ, REDIS_URL=redis_url, DATABASE_URL=f"sqlite:///{work / 'db.sqlite3'}", LOG_LEVEL="WARNING"
    )
    migrate(env)
    token = create_user(env, "bench", "viewer")
    port = free_port("tcp")
    daphne = start_daphne(env, port, work / "daphne.log")
    try:
        counter = multiprocessing.Value("q", 0)
        pub = multiprocessing.Process(
            target=publisher, args=(redis_url, args.drones, args.rate, args.duration, counter), daemon=True
        )
        cpu = CpuMeter(daphne.pid)
        clients_task = run_clients(port, token, args.clients, args.duration + 1.0, args.warmup)
        pub.start()
        cpu.start()
        stats = asyncio.run(clients_task)
        cpu.stop()
        pub.join(10)
    finally:
        daphne.stop()
    published = counter.value
    counted = published * (args.duration - args.warmup) / args.duration
    lat = [x for s in stats for x in s["latencies_ms"]]
    print(
        f"drones={args.drones} rate={args.rate:g}Hz clients={len(stats)} duration={args.duration:g}s "
        f"published={published} ({published / args.duration:.0f} msg/s)"
    )
    for index, s in enumerate(stats):
        print(
            f"  client {index}: frames={s['frames']} ({s['frames'] / (args.duration - args.warmup):.1f}/s) "
            f"samples={s['samples']} (~{100 * s['samples'] / counted:.1f}% of those published after warm-up) "
            f"dropped={s['dropped']}"
        )
    print(
        f"latency publish->websocket: p50={percentile(lat, 0.5):.1f} ms p99={percentile(lat, 0.99):.1f} ms "
        f"max={max(lat, default=float('nan')):.1f} ms "
        f"mean={statistics.fmean(lat) if lat else float('nan'):.1f} ms"
    )
    print(f"daphne CPU: {cpu.percent:.0f}% of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
