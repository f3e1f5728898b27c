"""What a flood of invented drones costs the bridge now that it knows drones by their keys (prints
figures): its resident memory and the fleet's size before and after N messages of N drone ids
nobody admitted, half unsigned and half signed by keys the ground was never given.

Run: .venv/bin/python bench/bench_auth_flood.py [-n 10000]
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import psutil
from common import bridge_env, migrate, ros_bench_session, start_bridge

REDIS_DB = 12


def _rss_mb(pid: int) -> float:
    return psutil.Process(pid).memory_info().rss / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=10_000, help="invented drone ids (one message each)")
    args = parser.parse_args()
    import redis

    from agent.protocol.signing import HmacKey, Signer
    from fleet.bridge import keys
    from fleet.tests import messages
    from fleet.tests.support import DroneNode

    with ros_bench_session() as base_url, tempfile.TemporaryDirectory(prefix="bench-flood-") as tmp:
        redis_url = base_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
        client = redis.Redis.from_url(redis_url, decode_responses=True)
        client.flushdb()
        env = bridge_env(os.environ, redis_url, f"sqlite:///{tmp}/db.sqlite3")
        migrate(env)
        bridge = start_bridge(env, Path(tmp) / "bridge.log", client)
        topics = {
            name: env[f"FLEETDECK_TOPIC_{name.upper()}"] for name in ("telem", "status", "sensors", "cmd")
        }
        topics["heartbeat"] = env["FLEETDECK_TOPIC_HEARTBEAT"]
        node = DroneNode(topics)
        try:
            node.wait_matched()
            time.sleep(2)
            before_mb = _rss_mb(bridge.pid)
            attacker = secrets.token_bytes(32)
            started = time.monotonic()
            for i in range(args.n):
                drone_id = f"fake{i:05d}"
                body = json.dumps(messages.telemetry(drone_id))
                if i % 2:
                    node.publish_unsigned("telem", body)
                else:
                    signer = Signer(HmacKey(f"{drone_id}@1", drone_id, attacker))
                    node.publish_unsigned("telem", signer.seal("telemetry", body))
                if i % 1000 == 999:
                    time.sleep(0.2)  # let the bridge's DDS reader keep up with one writer's burst
            published_s = time.monotonic() - started
            deadline = time.monotonic() + 60
            dropped = 0
            while time.monotonic() < deadline:
                counters = client.hgetall(keys.COUNTERS)
                dropped = sum(
                    int(counters.get(f"dropped.telemetry.{r}", 0)) for r in ("unsigned", "unknown_key")
                )
                if dropped >= args.n:
                    break
                time.sleep(0.5)
            after_mb = _rss_mb(bridge.pid)
            print(json.dumps({
                "invented_drones": args.n,
                "published_s": round(published_s, 2),
                "dropped": dropped,
                "fleet_size": client.scard(keys.DRONES),
                "bridge_rss_mb_before": round(before_mb, 1),
                "bridge_rss_mb_after": round(after_mb, 1),
            }))  # fmt: skip
        finally:
            node.close()
            bridge.stop()
            client.flushdb()


if __name__ == "__main__":
    main()
