"""Load generator: telemetry of N synthetic drones at 5 Hz on ROS 2 (no agents, no simulator).

Messages spread evenly over time; each is a valid telemetry message (docs/messages.md) plus
``sentNs``, the wall clock at publish time in ns, so a consumer can measure latency. Prints one
JSON line with what it published. Not a test.

The drones are shared among ``--writers`` DDS writers (a drone always on the same one, so its
samples stay in order), each with the agents' telemetry QoS (agent/node.py: reliable, the last
10 samples of each of its drones). One writer for 1,000 drones with a 10,000-sample history used to
deliver as little as 15-50 % of 5,000 samples a second on a 2-core host, spending a core inside
``Publisher.publish`` while its samples waited for acknowledgements; with 20 writers of 50 drones
each, every writer's history is 500 samples.

It publishes each message already serialized (:func:`cdr_string`, the bytes rclpy makes of a
``std_msgs/String``) rather than a ``String`` object: it stands in for 1,000 drones' computers on
the two cores the ground station is measured on, and the ~5,000 Python-to-C conversions a second
were CPU taken from the ground for nothing the drones' own processes would cost it.

With ``--cmd-topic`` and ``--status-topic`` the same node also plays the agents for commands: it
answers every command addressed to one of its drones at once with a ``success`` status, and the JSON
line lists, per ``cmdId``, when the command arrived and when the status was published (wall clock
ns), so a benchmark can time both legs of the command path.

Every message is signed with its drone's key, as an agent signs (agent/protocol/signing.py): the
keys are taken from the keystore of ``FLEETDECK_KEYSTORE`` (the bridge's; created there for drones
that have none), so the bridge's cost of verifying them is part of what a benchmark measures.

    .venv/bin/python bench/load_telemetry.py -n 1000 --seconds 20 [--rate-hz 5] [--topic /telem]
        [--writers 20]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agent.protocol.keystore import Keystore  # noqa: E402
from agent.protocol.signing import Signer, body_of  # noqa: E402
from agent.ros_env import apply_defaults  # noqa: E402

_REST = (
    '"armed":false,"battery":{{"remaining_percent":0.87,"voltage":12.1}},"flight_mode":"hold",'
    '"gpsInfo":{{"fixType":"fix_3d","satellites":11}},"heading":{heading},"healthFail":[],'
    '"home":{{"lat":40.63349,"lon":-8.6608147,"alt":8.196}},"landed_state":"on_ground",'
    '"position":{{"lat":{lat:.7f},"lon":-8.660815,"alt":8.2,"relative_alt":0.0}},"speed":0.0'
)


def cdr_string(text: str) -> bytes:
    """``serialize_message(String(data=text))``, without building the message: the CDR
    encapsulation header (little-endian), the length with its NUL, the UTF-8 bytes, the NUL."""
    data = text.encode()
    return b"\x00\x01\x00\x00" + (len(data) + 1).to_bytes(4, "little") + data + b"\x00"


def message(drone_id: str, index: int, seq: int) -> str:
    now_ns = time.time_ns()
    rest = _REST.format(heading=float(seq % 360), lat=40.63 + index * 1e-5)
    return (
        f'{{"droneId":"{drone_id}","timestamp":{now_ns // 1_000_000},"sentNs":{now_ns},"seq":{seq},{rest}}}'
    )


class CommandResponder:
    """Subscribes to the command topic and answers each command for ``drone_ids`` with ``success``.

    Spun by its own executor thread so the publishing loop never waits for it (the GIL is released
    while that loop sleeps between bursts)."""

    def __init__(self, node: object, cmd_topic: str, status_topic: str, signers: dict[str, Signer]):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self._string = String
        self._signers = signers
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100)
        self._status = node.create_publisher(String, status_topic, qos)
        node.create_subscription(String, cmd_topic, self._on_command, qos)
        self.times: dict[str, list[int]] = {}
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            self._executor.spin_once(timeout_sec=0.05)

    def _on_command(self, msg: object) -> None:
        arrived = time.time_ns()
        command = json.loads(body_of(msg.data))  # the bridge signed it; timing, not trust, is measured
        signer = self._signers.get(command.get("droneId"))
        if signer is None:
            return
        status = {"droneId": command["droneId"], "timestamp": arrived // 1_000_000,
                  "command": command["cmd"], "cmdId": command["cmdId"], "state": "success"}  # fmt: skip
        answered = time.time_ns()
        self._status.publish(self._string(data=signer.seal("status", json.dumps(status))))
        # The command's own timestamp is when the fleet client queued it (ms): it splits the path.
        self.times[command["cmdId"]] = [arrived, answered, command["timestamp"] * 1_000_000]

    def matched(self) -> bool:
        return self._status.get_subscription_count() > 0

    def stop(self) -> None:
        self._running = False
        self._thread.join(2)
        self._executor.shutdown()


#: Samples of each drone a writer keeps for late acknowledgements: what an agent's writer keeps.
HISTORY_PER_DRONE = 10


def pace(send: Callable[[int], None], rate: float, seconds: float) -> tuple[int, float, float]:
    """Call ``send(k)`` for k = 0, 1, ... ``rate * seconds`` times, evenly over time (bursts every
    2 ms); returns how many were sent, how long it took and how far the loop fell behind at worst
    (s)."""
    total = int(rate * seconds)
    sent = 0
    started = time.monotonic()
    late_max = 0.0
    while sent < total:
        due = min(total, int((time.monotonic() - started) * rate) + 1)
        if due - sent > 1:
            late_max = max(late_max, (due - sent) / rate)
        while sent < due:
            send(sent)
            sent += 1
        time.sleep(0.002)
    return sent, time.monotonic() - started, late_max


def publish(
    pubs: list[Any], signers: list[Signer], rate: float, seconds: float
) -> tuple[int, int, float, float]:
    """Publish ``rate * seconds`` messages evenly over time, drone after drone, drone ``i`` on writer
    ``i % len(pubs)``; returns how many were
    sent, how many the DDS writer refused, how long it took and how far the loop fell behind at
    worst (s). A refused write (``RCLError`` "cannot publish data", seen at 1,000 drones when the
    reliable writer's samples were not acknowledged in time) is counted, said once on stderr, and
    the load goes on: the benchmark that started it measures on, instead of every drone going
    silent for the rest of the run."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation

    refusal = rclpy_implementation.RCLError

    drones = len(signers)
    writers = [pubs[i % len(pubs)] for i in range(drones)]
    refused = 0

    def send(k: int) -> None:
        nonlocal refused
        i = k % drones
        signer = signers[i]
        try:
            writers[i].publish(
                cdr_string(signer.seal("telemetry", message(signer.key.owner, i, k // drones)))
            )
        except refusal as exc:
            if not rclpy.ok():  # shut down by a signal (the benchmark is done): stop here
                raise
            refused += 1
            if refused == 1:
                print(
                    f"load_telemetry: the DDS writer refused a sample, counting them: {exc}", file=sys.stderr
                )

    sent, elapsed, late_max = pace(send, rate, seconds)
    return sent, refused, elapsed, late_max


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--drones", type=int, default=100)
    parser.add_argument("--rate-hz", type=float, default=5.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--topic", default="/telem")
    parser.add_argument("--prefix", default="load")
    parser.add_argument("--wait-match-s", type=float, default=30.0)
    parser.add_argument("--writers", type=int, default=20, help="DDS writers the drones are shared among")
    parser.add_argument("--cmd-topic", help="answer commands on this topic (with --status-topic)")
    parser.add_argument("--status-topic", help="where the answers to commands go")
    parser.add_argument(
        "--linger-s", type=float, default=0.0, help="keep answering commands after publishing"
    )
    args = parser.parse_args()
    if args.writers < 1:
        parser.error(f"--writers must be at least 1, not {args.writers}")
    if not os.environ.get("FLEETDECK_KEYSTORE"):
        parser.error("FLEETDECK_KEYSTORE must name the bridge's keystore: the drones sign their messages")
    keystore = Keystore(Path(os.environ["FLEETDECK_KEYSTORE"]))

    apply_defaults()
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(f"load_telemetry_{int(time.time() * 1000) % 100000}")
    writers = max(1, min(args.writers, args.drones))
    depth = HISTORY_PER_DRONE * -(-args.drones // writers)  # the drones of the busiest writer
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth)
    pubs = [node.create_publisher(String, args.topic, qos) for _ in range(writers)]
    deadline = time.monotonic() + args.wait_match_s
    while min(p.get_subscription_count() for p in pubs) == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    matched = min(p.get_subscription_count() for p in pubs)

    ids = [f"{args.prefix}{i:04d}" for i in range(args.drones)]
    signers = [Signer(keystore.ensure_drone_key(drone_id)[0]) for drone_id in ids]
    responder = None
    if args.cmd_topic and args.status_topic:
        by_id = {s.key.owner: s for s in signers}
        responder = CommandResponder(node, args.cmd_topic, args.status_topic, by_id)
    sent, refused, elapsed, late_max = publish(pubs, signers, args.drones * args.rate_hz, args.seconds)
    # Reliable delivery of the tail: a writer that exits with unacknowledged samples loses them.
    from rclpy.duration import Duration

    acked = all([p.wait_for_all_acked(Duration(seconds=30)) for p in pubs])
    result = {
        "drones": args.drones,
        "published": sent,
        "refused": refused,
        "seconds": round(elapsed, 3),
        "rate": round(sent / elapsed, 1),
        "matched": matched,
        "writers": writers,
        "max_behind_s": round(late_max, 4),
        "all_acked": acked,
    }
    if responder is not None:
        time.sleep(args.linger_s)
        responder.stop()
        result["commands"] = responder.times
    print(json.dumps(result), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
