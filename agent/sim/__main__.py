"""``python -m agent.sim``: start a simulated fleet and print where each vehicle listens.

Exit status 0 after a stop (SIGINT or SIGTERM, at any moment, start-up included), 1 when a socket
cannot be bound, 2 with one line naming the bad file, key or value on bad configuration. The
simulator (and pymavlink with it) is imported only once the stop handlers are in place, so a stop
during start-up is never a ``KeyboardInterrupt`` a library could swallow (see :mod:`agent.ros_spin`).
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import replace
from typing import TYPE_CHECKING

from agent.ros_spin import StopRequest
from agent.sim.config import (
    AUTOPILOTS,
    ConfigError,
    SimConfig,
    default_fleet,
    load_fleet,
    parse_ready_after,
)

if TYPE_CHECKING:
    from agent.sim.server import Simulator


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agent.sim", description=__doc__)
    p.add_argument("-c", "--config", help="fleet file (docs/simulator.md); its simulator parts are read")
    p.add_argument(
        "-n", type=int, default=None, help="number of vehicles when no fleet file is given (default 1)"
    )
    p.add_argument(
        "--autopilot", choices=AUTOPILOTS, default="px4", help="personality of vehicles without one"
    )
    p.add_argument("--speedup", type=float, default=1.0, help="sim time = wall time x SPEEDUP")
    p.add_argument("--seed", type=int, default=0, help="seed for determinism")
    p.add_argument("--lat", type=float, help="spawn origin latitude (default 40.633490)")
    p.add_argument("--lon", type=float, help="spawn origin longitude (default -8.660815)")
    p.add_argument("--alt", type=float, help="spawn origin altitude AMSL in m (default 8.2)")
    p.add_argument("--udp-base", type=int, default=14540, help="vehicle i sends UDP to udp-host:(base+i)")
    p.add_argument("--udp-host", default="127.0.0.1", help="where the UDP streams go (default 127.0.0.1)")
    p.add_argument("--tcp-base", type=int, default=5760, help="vehicle i listens on TCP base+10*i; 0: any")
    p.add_argument("--control-port", type=int, default=0, help="JSON-lines control socket port; 0: any")
    p.add_argument("--bind", default="127.0.0.1", help="address the TCP, UDP and control sockets bind")
    p.add_argument("--step", type=float, default=0.02, help="physics step in sim seconds (default 0.02)")
    p.add_argument(
        "--ready-after",
        type=float,
        metavar="S",
        help="sim seconds after boot before a position estimate and arming, for vehicles whose "
        "fleet entry sets no ready_after_s (default: as the firmware, PX4 35, ArduPilot 40)",
    )
    return p


def config_from_args(args: argparse.Namespace) -> SimConfig:
    if args.config and args.n is not None:
        raise ConfigError("-n: give either a fleet file (-c) or a vehicle count (-n), not both")
    if not 0 < args.speedup <= 1000:
        raise ConfigError(f"--speedup: must be in (0, 1000], got {args.speedup}")
    if not 0.001 <= args.step <= 0.1:
        raise ConfigError(f"--step: must be in [0.001, 0.1] s, got {args.step}")
    if args.lat is not None and not -90 <= args.lat <= 90:
        raise ConfigError(f"--lat: must be in [-90, 90], got {args.lat}")
    if args.lon is not None and not -180 <= args.lon <= 180:
        raise ConfigError(f"--lon: must be in [-180, 180], got {args.lon}")
    if args.config:
        vehicles = load_fleet(args.config, args.autopilot)
    else:
        n = 1 if args.n is None else args.n
        if not 1 <= n <= 1000:
            raise ConfigError(f"-n: must be in [1, 1000], got {n}")
        vehicles = default_fleet(n, args.autopilot, args.lat, args.lon, args.alt)
    if args.ready_after is not None:
        ready = parse_ready_after(args.ready_after, "--ready-after")
        vehicles = tuple(
            v if v.ready_after_s is not None else replace(v, ready_after_s=ready) for v in vehicles
        )
    n = len(vehicles)
    if not 1 <= args.udp_base <= 65535 - n:
        raise ConfigError(f"--udp-base: must leave room for {n} ports below 65536, got {args.udp_base}")
    if args.tcp_base and not 1 <= args.tcp_base <= 65535 - 10 * (n - 1):
        raise ConfigError(f"--tcp-base: must leave room for {n} ports (10 apart), got {args.tcp_base}")
    if not 0 <= args.control_port <= 65535:
        raise ConfigError(f"--control-port: must be in [0, 65535], got {args.control_port}")
    return replace(
        SimConfig(),
        vehicles=vehicles,
        speedup=args.speedup,
        seed=args.seed,
        udp_base=args.udp_base,
        udp_host=args.udp_host,
        tcp_base=args.tcp_base,
        control_port=args.control_port,
        bind=args.bind,
        step_s=args.step,
    )


def main(argv: list[str] | None = None) -> int:
    with StopRequest() as stop:
        # Until the simulator runs there is nothing to wind down: a stop ends the process at once.
        with stop.exiting_at_once("agent.sim"):
            args = build_parser().parse_args(argv)
            try:
                cfg = config_from_args(args)
            except ConfigError as exc:
                print(f"agent.sim: bad config: {exc}", file=sys.stderr)
                return 2
            from agent.sim.server import Simulator

            sim = Simulator(cfg)
            try:
                sim.open()
            except OSError as exc:
                print(f"agent.sim: {exc.strerror or exc}", file=sys.stderr)
                return 1
            threading.Thread(target=_stop_on_request, args=(stop, sim), name="stop", daemon=True).start()
        try:
            for line in sim.describe_lines():
                print(line)
            assert sim.control is not None  # opened above
            port = sim.control.port
            print(f"control {cfg.bind}:{port} speedup={cfg.speedup:g} seed={cfg.seed}", flush=True)
            sim.run()
        finally:
            sim.close()
        print(f"agent.sim: stopped by {stop.name()}", file=sys.stderr)
        return 0


def _stop_on_request(stop: StopRequest, sim: Simulator) -> None:
    """The stop handlers only set a flag; this ends the simulator's loop when it is set."""
    while not stop.wait(3600.0):
        pass
    sim.stop()


if __name__ == "__main__":
    sys.exit(main())
