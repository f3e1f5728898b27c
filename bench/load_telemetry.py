"""Load generator: telemetry of N synthetic drones at 5 Hz on ROS 2 (no agents, no simulator).

One publisher, messages spread evenly over time; each message is a valid telemetry message (seed
Example 19) plus ``sentNs``, the wall clock at publish time in ns, so a consumer can measure
latency. Prints one JSON line with what it published. Not a test.

    .venv/bin/python bench/load_telemetry.py -n 1000 --seconds 20 [--rate-hz 5] [--topic /telem]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agent.ros_env import apply_defaults  # noqa: E402

_REST = (
    '"armed":false,"battery":{{"remaining_percent":0.87,"voltage":12.1}},"flight_mode":"hold",'
    '"gpsInfo":{{"fixType":"fix_3d","satellites":11}},"heading":{heading},"healthFail":[],'
    '"home":{{"lat":40.63349,"lon":-8.6608147,"alt":8.196}},"landed_state":"on_ground",'
    '"position":{{"lat":{lat:.7f},"lon":-8.660815,"alt":8.2,"relative_alt":0.0}},"speed":0.0'
)


def message(drone_id: str, index: int, seq: int) -> str:
    now_ns = time.time_ns()
    rest = _REST.format(heading=float(seq % 360), lat=40.63 + index * 1e-5)
    return (
        f'{{"droneId":"{drone_id}","timestamp":{now_ns // 1_000_000},"sentNs":{now_ns},"seq":{seq},{rest}}}'
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--drones", type=int, default=100)
    parser.add_argument("--rate-hz", type=float, default=5.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--topic", default="/telem")
    parser.add_argument("--prefix", default="load")
    parser.add_argument("--wait-match-s", type=float, default=30.0)
    args = parser.parse_args()

    apply_defaults()
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(f"load_telemetry_{int(time.time() * 1000) % 100000}")
    # One writer carries every drone: give it the history of N agents' writers (2 s at 5 Hz).
    depth = max(1000, int(args.drones * args.rate_hz * 2))
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth)
    pub = node.create_publisher(String, args.topic, qos)
    deadline = time.monotonic() + args.wait_match_s
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    matched = pub.get_subscription_count()

    ids = [f"{args.prefix}{i:04d}" for i in range(args.drones)]
    rate = args.drones * args.rate_hz
    total = int(rate * args.seconds)
    sent = 0
    started = time.monotonic()
    late_max = 0.0
    while sent < total:
        due = min(total, int((time.monotonic() - started) * rate) + 1)
        if due - sent > 1:
            late_max = max(late_max, (due - sent) / rate)
        while sent < due:
            i = sent % args.drones
            pub.publish(String(data=message(ids[i], i, sent // args.drones)))
            sent += 1
        time.sleep(0.002)
    elapsed = time.monotonic() - started
    # Reliable delivery of the tail: a writer that exits with unacknowledged samples loses them.
    from rclpy.duration import Duration

    acked = pub.wait_for_all_acked(Duration(seconds=30))
    print(
        json.dumps(
            {
                "drones": args.drones,
                "published": sent,
                "seconds": round(elapsed, 3),
                "rate": round(sent / elapsed, 1),
                "matched": matched,
                "max_behind_s": round(late_max, 4),
                "all_acked": acked,
            }
        ),
        flush=True,
    )
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
