"""Benchmark: CPU and memory of one drone agent publishing telemetry at 5 Hz.

Starts the simulator and one agent as real processes (the test harness's, not a copy), puts the
drone in a hover over ROS 2, then samples the agent's CPU time and RSS with psutil while a ROS 2
subscriber in this process counts the telemetry it really receives. Prints figures; not a test.

    .venv/bin/python bench/bench_agent.py [--autopilot px4|ardupilot] [--seconds 30]

Targets: agent <= 5 % of one core and <= 100 MB RSS at 5 Hz telemetry.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.ros_env import apply_defaults
from tests.isolation import claim_ros_domain
from tests.support.fleet import flying_stack

DRONE = "bench01"


def measure(autopilot: str, seconds: float) -> None:
    with tempfile.TemporaryDirectory() as tmp, flying_stack(Path(tmp), autopilot, DRONE, 1.0) as stack:
        _sim, agent, probe = stack
        probe.arm_when_ready(DRONE)
        takeoff = probe.send(DRONE, "takeoff", alt=10)
        probe.wait_state(takeoff, "finish", 60)
        proc = psutil.Process(agent.proc.pid)
        time.sleep(2)
        cpu0, wall0 = sum(proc.cpu_times()[:2]), time.monotonic()
        count0 = sum(1 for t in probe.messages("/telem") if t["droneId"] == DRONE)
        rss_max = 0
        while time.monotonic() - wall0 < seconds:
            rss_max = max(rss_max, proc.memory_info().rss)
            time.sleep(0.5)
        cpu1, wall1 = sum(proc.cpu_times()[:2]), time.monotonic()
        count1 = sum(1 for t in probe.messages("/telem") if t["droneId"] == DRONE)
    elapsed = wall1 - wall0
    print(f"bench_agent autopilot={autopilot} seconds={seconds:.0f} telemetryRateMs=200 (hovering)")
    print(f"  agent CPU: {100 * (cpu1 - cpu0) / elapsed:.2f} % of one core (target <= 5 %)")
    print(f"  agent RSS: {rss_max / 2**20:.1f} MiB max (target <= 100 MB)")
    print(f"  telemetry received: {(count1 - count0) / elapsed:.2f} msg/s (expected 5.00)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4")
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    apply_defaults(os.environ)
    try:
        measure(args.autopilot, args.seconds)
    finally:
        claim.release()


if __name__ == "__main__":
    main()
