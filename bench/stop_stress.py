"""Ctrl-C at random moments: how an agent or a temperature sensor process ends, over many starts.

    .venv/bin/python bench/stop_stress.py --process agent --runs 100 --min-s 0 --max-s 2.5
    .venv/bin/python bench/stop_stress.py --process sensor --runs 100 --min-s 0.2 --max-s 2
    git archive COMMIT | tar -x -C /tmp/old && \
    .venv/bin/python bench/stop_stress.py --process agent --tree /tmp/old --no-hold

Starts and stops the process through the launcher's own supervisor, the way the launcher does
(own session, stop signals held until the process handles them), sends SIGINT after a uniformly
random delay, and counts how it ended: ``0`` is a clean stop; ``traceback`` any run that printed
one; ``-2`` died of the signal; ``hung`` still running ``--hang-s`` after the signal (the supervisor
aborts it, so its Python stacks are printed); any other exit status as itself. An agent flies one
vehicle of a simulator started for the run; a sensor gets its drone's telemetry at
``--telemetry-hz`` from a node in this process. Also prints the slowest stop (SIGINT to exit) and
how many took over a second. ``--tree`` runs the processes from another checkout (an older commit,
to compare); ``--no-hold`` starts them with their stop signals not held, as a program started by
hand or by another supervisor gets them (and as the launcher did before it held them). Prints one
JSON line. Not a test: the outcome is a rate, not a yes or no.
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
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agent.launch.supervisor import Child, Supervisor  # noqa: E402
from agent.protocol.keystore import Keystore  # noqa: E402
from agent.protocol.signing import Signer  # noqa: E402
from agent.ros_env import apply_defaults  # noqa: E402
from agent.ros_spin import init_ros  # noqa: E402
from bench.load_telemetry import message  # noqa: E402
from tests.isolation import claim_ros_domain, free_port, free_port_base  # noqa: E402

SENSOR_YAML = "droneId: stress01\ntelemTopic: /telem\nsensorTopic: /sensors\nrate: 200\nkeyFile: {key}\n"


def _keystore(workdir: Path) -> Keystore:
    """The run's keys: the drone's (the agent and the sensor sign with it) and the ground's."""
    keystore = Keystore(workdir / "keys")
    keystore.ensure_ground_key()
    keystore.ensure_drone_key("stress01")
    return keystore


def feed(stop: threading.Event, hz: float, keystore: Keystore) -> None:
    """Publish the sensor's drone's telemetry until ``stop`` is set (own context, no handlers)."""
    import rclpy
    from std_msgs.msg import String

    context = rclpy.Context()
    init_ros(context)
    node = rclpy.create_node("stop_stress_feed", context=context)
    pub = node.create_publisher(String, "/telem", 10)
    out, seq = String(), 0
    signer = Signer(keystore.drone_keys("stress01")[0])
    while not stop.wait(1.0 / hz):
        seq += 1
        out.data = signer.seal("telemetry", message("stress01", 0, seq))
        pub.publish(out)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@contextmanager
def sensor_under_test(workdir: Path, args: argparse.Namespace) -> Iterator[list[str]]:
    """The sensor's command line, with its drone's telemetry published meanwhile."""
    keystore = _keystore(workdir)
    config = workdir / "sensor.yml"
    config.write_text(SENSOR_YAML.format(key=keystore.drone_key("stress01")))
    stop = threading.Event()
    feeder = threading.Thread(target=feed, args=(stop, args.telemetry_hz, keystore), daemon=True)
    feeder.start()
    try:
        yield [sys.executable, "-m", "agent.sensors.temperature", "-c", str(config)]
    finally:
        stop.set()
        feeder.join(5)


@contextmanager
def agent_under_test(workdir: Path, _args: argparse.Namespace) -> Iterator[list[str]]:
    """The agent's command line, with a one-vehicle simulator running for it meanwhile."""
    udp, tcp = free_port_base(1, 1, "udp"), free_port_base(1, 10, "tcp")
    config = workdir / "agent.yml"
    keystore = _keystore(workdir)
    keys = f"keyFile: {keystore.drone_key('stress01')}\ngroundKeyFile: {keystore.ground_pub}\n"
    config.write_text(f"port: udp://127.0.0.1:{udp}\n{keys}")
    sim_argv = [sys.executable, "-m", "agent.sim", "-n", "1", "--udp-base", str(udp), "--tcp-base", str(tcp)]
    sim_argv += ["--control-port", str(free_port("tcp"))]
    simulator = Supervisor(out=io.StringIO(), env=_env())
    simulator.start_ready(Child("sim", sim_argv, ready="control "), threading.Event())
    try:
        yield [sys.executable, "-m", "agent", "stress01", "-c", str(config)]
    finally:
        simulator.stop_all()


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.getcwd()}  # the checkout of --tree (``-m`` looks there first)


def one_run(argv: list[str], delay_s: float, args: argparse.Namespace) -> tuple[str, float, str]:
    """(outcome, seconds from SIGINT to exit, output) for one start and one SIGINT."""
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=args.hang_s, env=_env())
    supervisor.start(Child("proc", argv, hold_signals=not args.no_hold))
    time.sleep(delay_s)
    sent = time.monotonic()
    (status,) = supervisor.stop_all().values()
    latency = time.monotonic() - sent
    output = out.getvalue()
    # The supervisor aborts (SIGABRT, stacks printed) or kills whatever outlives the grace period.
    if status in (-signal.SIGABRT, -signal.SIGKILL):
        return "hung", latency, output
    return ("traceback" if "Traceback" in output else str(status)), latency, output


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--process", choices=["agent", "sensor"], default="sensor")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--min-s", type=float, default=0.2, help="shortest delay before SIGINT")
    parser.add_argument("--max-s", type=float, default=2.0, help="longest delay before SIGINT")
    parser.add_argument("--telemetry-hz", type=float, default=200.0, help="sensor only")
    parser.add_argument("--hang-s", type=float, default=5.0, help="still running this long: hung")
    parser.add_argument("--tree", type=Path, default=ROOT, help="checkout to run the processes from")
    parser.add_argument("--no-hold", action="store_true", help="do not hold the stop signals at start")
    args = parser.parse_args()
    os.chdir(args.tree)
    claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    apply_defaults()
    try:
        outcomes, slowest, over_1s = stress(args)
    finally:
        claim.release()
    summary = {
        "process": args.process,
        "tree": str(args.tree),
        "held": not args.no_hold,
        "runs": args.runs,
        "delay_s": [args.min_s, args.max_s],
        "outcomes": dict(outcomes),
        "slowest_stop_s": round(slowest, 3),
        "stops_over_1s": over_1s,
    }
    print(json.dumps(summary))


def stress(args: argparse.Namespace) -> tuple[Counter[str], float, int]:
    outcomes: Counter[str] = Counter()
    slowest, over_1s = 0.0, 0
    under_test = agent_under_test if args.process == "agent" else sensor_under_test
    with tempfile.TemporaryDirectory(prefix="stop-stress-") as tmp, under_test(Path(tmp), args) as argv:
        for run in range(args.runs):
            delay = random.uniform(args.min_s, args.max_s)
            outcome, latency, output = one_run(argv, delay, args)
            outcomes[outcome] += 1
            slowest, over_1s = max(slowest, latency), over_1s + (latency > 1.0)
            if outcome != "0" or latency > 1.0:
                tail = "\n  ".join(output.splitlines()[-(40 if outcome == "hung" else 3) :])
                report = f"run {run} (SIGINT at {delay:.3f} s): {outcome}, stopped in {latency:.2f} s"
                print(f"{report}\n  {tail}", file=sys.stderr, flush=True)
    return outcomes, slowest, over_1s


if __name__ == "__main__":
    main()
