"""The bridge's CPU per telemetry message: N synthetic drones at 5 Hz, the bridge alone.

Starts a real ``manage.py fleet_bridge`` (private topics, the bench's Redis, a fresh SQLite file)
and ``bench/load_telemetry.py``; after a warm-up, over ``--seconds`` it reads the bridge's CPU time
(psutil, all threads) and its counters (``fd:bridge:counters``), and prints per second what the
bridge received, wrote and dropped, and its CPU per message handled (received minus dropped as
``late`` before any work). With ``--py-spy PATH`` it also records the bridge (its own pid, no
other process) over the same window, as a raw collapsed-stack file at PATH: only the thread
holding the GIL is sampled (``--gil``), which is where the Python work that limits it goes. Not a test.

    .venv/bin/python bench/bench_bridge_cpu.py [--drones 1000] [--seconds 20] [--py-spy /tmp/b.txt]

``thread_cpu_pct`` names the Python threads as ``py-spy dump`` does (ingest, ros, redis-writer...),
the DDS threads by their own names (``dds.shm.*`` receives from shared memory).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import ROOT, CpuMeter, bridge_env, migrate, ros_bench_session, start_bridge

#: py-spy to record with (``PY_SPY=/path/to/py-spy`` when it is not on the PATH).
PY_SPY = os.environ.get("PY_SPY", "py-spy")


def counters(client: Any) -> dict[str, int]:
    return {name: int(value) for name, value in client.hgetall("fd:bridge:counters").items()}


def python_thread_names(pid: int) -> dict[str, str]:
    """Native thread id -> Python thread name, from ``py-spy dump`` (Python does not name its
    threads for the OS: /proc gives "python" for all of them); empty without py-spy."""
    try:
        out = subprocess.run(
            [PY_SPY, "dump", "--pid", str(pid)], check=False, capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired):
        return {}
    return dict(re.findall(r'^Thread (?:0x[0-9A-Fa-f]+ )?\(?(\d+)\)?[^"\n]*"([^"]+)"', out.stdout, re.M))


def thread_cpu_s(pid: int, names: dict[str, str]) -> dict[str, float]:
    """CPU seconds (user + system) of each thread of ``pid`` by its name (/proc/PID/task)."""
    ticks = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = names.get(task.name) or (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue  # the thread ended
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / ticks
    return out


def per_message_us(
    before: dict[str, float], after: dict[str, float], thread: str, count: int
) -> float | None:
    if thread not in after or count <= 0:
        return None
    return round(1e6 * (after[thread] - before.get(thread, 0.0)) / count, 1)


def run(n: int, args: argparse.Namespace, redis_url: str, work: Path) -> dict[str, Any]:
    import redis

    client = redis.Redis.from_url(redis_url, decode_responses=True)
    client.flushdb()
    env = bridge_env(
        {**os.environ, "FLEETDECK_MAX_DRONES": str(n + 10)}, redis_url, f"sqlite:///{work}/db.sqlite3"
    )
    migrate(env)
    bridge = start_bridge(env, work / "bridge.log", client)
    argv = [sys.executable, "bench/load_telemetry.py", "-n", str(n), "--seconds", "3600"]
    gen = subprocess.Popen(
        [*argv, "--topic", env["FLEETDECK_TOPIC_TELEM"], "--rate-hz", str(args.rate_hz)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=(work / "load.log").open("w"),
    )
    try:
        time.sleep(args.warm_up)
        names = python_thread_names(bridge.pid)
        before, cpu, threads0 = (
            counters(client),
            CpuMeter(bridge.pid).start(),
            thread_cpu_s(bridge.pid, names),
        )
        spy = None
        if args.py_spy is not None:
            spy = subprocess.Popen(
                [PY_SPY, "record", "--pid", str(bridge.pid), "--duration", str(int(args.seconds)),
                 "--format", "raw", "--threads", "--gil", "-o", str(args.py_spy), "--nonblocking"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )  # fmt: skip
        start = time.monotonic()
        time.sleep(args.seconds)
        # Both reads lag the bridge's once-a-second counter flush alike.
        after, _, threads1 = counters(client), cpu.stop(), thread_cpu_s(bridge.pid, names)
        elapsed = time.monotonic() - start
        if spy is not None:
            spy.wait(60)
    finally:
        gen.terminate()
        gen.wait(30)
        bridge.stop()
    delta = {k: v - before.get(k, 0) for k, v in after.items() if "telemetry" in k}
    per_s = {k: round(v / elapsed) for k, v in sorted(delta.items())}
    handled = delta.get("received.telemetry", 0) - delta.get("dropped.telemetry.late", 0)
    return {
        "drones": n,
        "telemetry_per_s": per_s,
        "handled_per_s": round(handled / elapsed),
        "bridge_cpu_pct": round(cpu.percent, 1),
        "us_per_handled_message": round(1e4 * cpu.percent * elapsed / max(1, handled), 1),
        # The ros thread takes every message from DDS; the ingest thread works on those not late.
        "ros_us_per_received": per_message_us(threads0, threads1, "ros", delta.get("received.telemetry", 0)),
        "ingest_us_per_handled": per_message_us(threads0, threads1, "ingest", handled),
        "thread_cpu_pct": {
            name: round(100 * (cpu_s - threads0.get(name, 0.0)) / elapsed, 1)
            for name, cpu_s in sorted(threads1.items(), key=lambda x: -x[1])
            if cpu_s - threads0.get(name, 0.0) > 0.01 * elapsed
        },
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", type=int, default=1000)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--warm-up", type=float, default=8.0)
    parser.add_argument("--rate-hz", type=float, default=5.0)
    parser.add_argument("--py-spy", type=Path, help="record the bridge with py-spy (raw format) here")
    args = parser.parse_args()
    with ros_bench_session() as redis_url, tempfile.TemporaryDirectory(prefix="bench-bridge-cpu-") as tmp:
        print(json.dumps(run(args.drones, args, redis_url, Path(tmp))), flush=True)


if __name__ == "__main__":
    main()
