"""Load generator without ROS 2 or the bridge: N drones' telemetry at 5 Hz written to Redis as the
bridge writes it, by the bridge's own :class:`~fleet.bridge.redis_writer.RedisWriter` (the latest
sample of each drone SET, every sample PUBLISHed on its drone's channel and in the telemetry batch
the web processes read). Not a test.

It isolates what follows the bridge (Redis, daphne, the websocket, the page) from the bridge's own
CPU: on a 2-core host the bridge handles fewer messages than 1,000 drones at 5 Hz send it while the
browser runs beside it, so the page is never measured under the full load through the real path
(docs/performance.md). The messages are those of ``bench/load_telemetry.py`` (the same
``message()``, the text the bridge would store), for drones the ground already knows: run it after
the real path registered them, and with the bridge stopped, or both write.

    .venv/bin/python bench/redis_telemetry.py REDIS_URL -n 1000 --seconds 20 [--rate-hz 5] [--prefix load]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import time
from pathlib import Path

import redis

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from load_telemetry import message, pace

from fleet.bridge.counters import Counters
from fleet.bridge.redis_writer import RedisWriter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("redis_url")
    parser.add_argument("-n", "--drones", type=int, default=100)
    parser.add_argument("--rate-hz", type=float, default=5.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--prefix", default="load")
    args = parser.parse_args()
    if args.drones < 1:
        parser.error(f"--drones must be at least 1, not {args.drones}")
    # SIGTERM (the benchmark is done) ends the pacing loop like Ctrl-C, so the line below is printed.
    signal.signal(signal.SIGTERM, signal.default_int_handler)

    counters = Counters()
    writer = RedisWriter(redis.Redis.from_url(args.redis_url), counters)
    writer.start()
    ids = [f"{args.prefix}{i:04d}" for i in range(args.drones)]

    def send(k: int) -> None:
        i = k % args.drones
        writer.put_telemetry(ids[i], message(ids[i], i, k // args.drones), time.time_ns() // 1_000_000)

    started = time.monotonic()
    with contextlib.suppress(KeyboardInterrupt):  # stopped early: what was written is the result
        pace(send, args.drones * args.rate_hz, args.seconds)
    writer.stop()
    elapsed = time.monotonic() - started
    written = counters.totals().get("written.telemetry", 0)
    result = {"drones": args.drones, "written": written, "seconds": round(elapsed, 3)}
    print(json.dumps({**result, "rate": round(written / elapsed, 1)}), flush=True)


if __name__ == "__main__":
    main()
