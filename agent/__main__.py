"""``python -m agent DRONE_ID [-c cfg.yml]``: run one drone's agent.

Exit status: 0 after a clean stop (Ctrl-C, SIGTERM), 1 when no flight controller answered within
``connectTimeoutS``, 2 for a bad drone id, configuration file or port.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys

from agent.config import ConfigError, load_config
from agent.protocol.schemas import DRONE_ID_PATTERN

log = logging.getLogger("agent")


def _apply_ros_defaults() -> None:
    """Keep DDS discovery on this host unless the environment says otherwise (before rclpy)."""
    try:
        from agent.ros_env import apply_defaults
    except ImportError:  # pragma: no cover - ros_env ships with the agent
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        return
    apply_defaults()


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m agent", description="Fleetdeck drone agent")
    parser.add_argument("drone_id", metavar="DRONE_ID", help="this drone's id, e.g. drone01")
    parser.add_argument("-c", "--config", metavar="CFG.yml", help="YAML configuration (seed Table 4.1)")
    parser.add_argument(
        "--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="default INFO"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=args.log_level, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stderr
    )
    if not re.match(DRONE_ID_PATTERN, args.drone_id):
        print(
            f"agent: invalid DRONE_ID {args.drone_id!r}: use 1-64 letters, digits, '_', '.' or '-'",
            file=sys.stderr,
        )
        return 2
    try:
        config = load_config(args.config)
    except ConfigError as exc:
        print(f"agent: {exc}", file=sys.stderr)
        return 2
    _apply_ros_defaults()

    from agent.mavlink import open_flight_controller
    from agent.mavlink.driver import DriverError

    try:
        fc = open_flight_controller(config.port)
    except (DriverError, ValueError) as exc:
        print(f"agent: cannot open port {config.port!r}: {exc}", file=sys.stderr)
        return 2
    try:
        fc.start()
        log.info("%s - Waiting for a flight controller on %s", args.drone_id, config.port)
        if not fc.wait_connected(config.connect_timeout_s):
            print(
                f"agent: {args.drone_id}: no flight controller on {config.port} "
                f"within {config.connect_timeout_s:g} s",
                file=sys.stderr,
            )
            return 1
        from agent.node import run

        return run(args.drone_id, config, fc)
    except KeyboardInterrupt:
        return 0
    finally:
        fc.close()


if __name__ == "__main__":
    sys.exit(main())
