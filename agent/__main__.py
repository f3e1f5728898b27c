"""``python -m agent DRONE_ID [-c cfg.yml]``: run one drone's agent.

Exit status: 0 after a clean stop (SIGINT or SIGTERM, at any moment, start-up included), 1 when no
flight controller answered within ``connectTimeoutS``, 2 for a bad drone id, configuration file or
port (a ``udp://`` port that another process already listens on included).

Only the standard library and :mod:`agent.ros_spin` are imported before the stop handlers are in
place; everything heavy comes after, so that a stop during start-up is never a ``KeyboardInterrupt``
a library could swallow (see :mod:`agent.ros_spin`).
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
from typing import TYPE_CHECKING

from agent.ros_spin import StopRequest

if TYPE_CHECKING:
    from agent.auth import AgentAuth
    from agent.config import AgentConfig
    from agent.mavlink.driver import FlightController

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
    parser.add_argument("-c", "--config", metavar="CFG.yml", help="YAML configuration (docs/agent.md)")
    parser.add_argument(
        "--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="default INFO"
    )
    return parser.parse_args(argv)


class StartError(Exception):
    """The agent cannot start; ``status`` is its exit status, the message its one line."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def main(argv: list[str] | None = None) -> int:
    with StopRequest() as stop:
        try:
            return _start(parse_args(argv), stop)
        except StartError as exc:
            print(f"agent: {exc}", file=sys.stderr)
            return exc.status


def _start(args: argparse.Namespace, stop: StopRequest) -> int:
    """Configure, open and wait for the flight controller, then run the node. Until the node is
    created, a stop ends the process at once (see :mod:`agent.ros_spin`)."""
    with stop.exiting_at_once("agent"):
        logging.basicConfig(
            level=args.log_level, format="%(asctime)s %(levelname)s %(message)s", stream=sys.stderr
        )
        config = _configure(args)
        auth = _keys(args.drone_id, config)
        fc = _open(config)
    try:
        with stop.exiting_at_once(f"agent: {args.drone_id}"):
            _connect(args.drone_id, config, fc)
            from agent.node import run
        return run(args.drone_id, config, fc, auth, stop)
    finally:
        fc.close()


def _configure(args: argparse.Namespace) -> AgentConfig:
    from agent.config import ConfigError, load_config
    from agent.protocol.schemas import DRONE_ID_PATTERN

    if not re.match(DRONE_ID_PATTERN, args.drone_id):
        raise StartError(2, f"invalid DRONE_ID {args.drone_id!r}: use 1-64 letters, digits, '_', '.' or '-'")
    try:
        config = load_config(args.config)
    except ConfigError as exc:
        raise StartError(2, str(exc)) from None
    _apply_ros_defaults()
    return config


def _keys(drone_id: str, config: AgentConfig) -> AgentAuth:
    """This drone's key and the ground's public keys, or exit status 2 naming what is missing."""
    from agent.auth import AgentAuth, AuthError

    try:
        return AgentAuth.load(drone_id, config.key_file, config.ground_key_file, config.signature_window_ms)
    except AuthError as exc:
        raise StartError(2, f"{drone_id}: {exc}") from None


def _open(config: AgentConfig) -> FlightController:
    """The flight controller of ``config.port``, not started; a port another process holds is refused."""
    from agent.mavlink import open_flight_controller
    from agent.mavlink.connection import check_local_port
    from agent.mavlink.driver import DriverError

    try:
        fc = open_flight_controller(config.port)
        check_local_port(config.port)
    except (DriverError, OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise StartError(2, f"cannot open port {config.port!r}: {reason}") from None
    return fc


def _connect(drone_id: str, config: AgentConfig, fc: FlightController) -> None:
    fc.start()
    log.info("%s - Waiting for a flight controller on %s", drone_id, config.port)
    if not fc.wait_connected(config.connect_timeout_s):
        raise StartError(
            1, f"{drone_id}: no flight controller on {config.port} within {config.connect_timeout_s:g} s"
        )


if __name__ == "__main__":
    sys.exit(main())
