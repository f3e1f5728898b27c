"""Ctrl-C at random moments: how a temperature sensor process ends, over many starts.

    .venv/bin/python bench/stop_stress.py --runs 100 --min-s 0.2 --max-s 2

Starts and stops the sensor through the launcher's own supervisor (own session, default SIGINT), feeds it
telemetry of its drone at ``--telemetry-hz`` from a node in this process, sends SIGINT after a
uniformly random delay, and counts the exit statuses: 0 is a clean stop, -2 died of the signal
before it had installed its handlers, anything else (1: a traceback) is a shutdown race. A process
still running ``--hang-s`` after the signal counts as hung; the supervisor aborts it, so its Python
stacks are printed. Prints one JSON line. Not a test: the outcome is a rate, not a yes or no.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agent.launch.supervisor import Child, Supervisor  # noqa: E402
from agent.ros_env import apply_defaults  # noqa: E402
from agent.ros_spin import init_ros  # noqa: E402
from bench.load_telemetry import message  # noqa: E402
from tests.isolation import claim_ros_domain  # noqa: E402

SENSOR_YAML = "droneId: stress01\ntelemTopic: /telem\nsensorTopic: /sensors\nrate: 200\n"


def feed(stop: threading.Event, hz: float) -> None:
    """Publish the sensor's drone's telemetry until ``stop`` is set (own context, no handlers)."""
    import rclpy
    from std_msgs.msg import String

    context = rclpy.Context()
    init_ros(context)
    node = rclpy.create_node("stop_stress_feed", context=context)
    pub = node.create_publisher(String, "/telem", 10)
    out, seq = String(), 0
    while not stop.wait(1.0 / hz):
        seq += 1
        out.data = message("stress01", 0, seq)
        pub.publish(out)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def one_run(config: Path, delay_s: float, hang_s: float) -> tuple[str, str]:
    """(outcome, output) for one start and one SIGINT, through the launcher's own supervisor."""
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=hang_s, env={**os.environ, "PYTHONPATH": str(ROOT)})
    supervisor.start(Child("sensor", [sys.executable, "-m", "agent.sensors.temperature", "-c", str(config)]))
    time.sleep(delay_s)
    (status,) = supervisor.stop_all().values()
    # The supervisor aborts (SIGABRT, stacks printed) or kills whatever outlives the grace period.
    return ("hung" if status in (-signal.SIGABRT, -signal.SIGKILL) else str(status)), out.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--min-s", type=float, default=0.2, help="shortest delay before SIGINT")
    parser.add_argument("--max-s", type=float, default=2.0, help="longest delay before SIGINT")
    parser.add_argument("--telemetry-hz", type=float, default=200.0)
    parser.add_argument("--hang-s", type=float, default=5.0, help="still running this long: hung")
    args = parser.parse_args()
    claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    apply_defaults()
    try:
        outcomes = stress(args)
    finally:
        claim.release()
    print(json.dumps({"runs": args.runs, "delay_s": [args.min_s, args.max_s], "outcomes": dict(outcomes)}))


def stress(args: argparse.Namespace) -> Counter[str]:
    stop = threading.Event()
    feeder = threading.Thread(target=feed, args=(stop, args.telemetry_hz), daemon=True)
    feeder.start()
    outcomes: Counter[str] = Counter()
    with tempfile.TemporaryDirectory(prefix="stop-stress-") as workdir:
        config = Path(workdir) / "sensor.yml"
        config.write_text(SENSOR_YAML)
        for run in range(args.runs):
            outcome, output = one_run(config, random.uniform(args.min_s, args.max_s), args.hang_s)
            outcomes[outcome] += 1
            if outcome != "0":
                tail = "\n  ".join(output.splitlines()[-(40 if outcome == "hung" else 3) :])
                print(f"run {run}: {outcome}\n  {tail}", file=sys.stderr, flush=True)
    stop.set()
    feeder.join(5)
    return outcomes


if __name__ == "__main__":
    main()
