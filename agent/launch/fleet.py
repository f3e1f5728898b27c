"""A simulated fleet under a :class:`~agent.launch.supervisor.Supervisor`: the launcher's options, the
plan, the files it writes and the processes it starts, shared by ``python -m agent.launch`` and
``./fleetdeck run``.

Two steps, so that each can grow on its own: :func:`prepare_fleet` is everything done before a
process starts (the plan with its ports, the configuration files of the simulator, the agents and
the sensors, and each drone's key in the keystore: the ground knows a drone by its key); :func:`start_fleet`
starts the simulator, waits until it listens, and only then starts the agents and sensors.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agent.launch.plan import (
    FleetPlan,
    LaunchError,
    WrittenConfigs,
    plan_default,
    plan_from_file,
    write_configs,
)
from agent.launch.ports import PortChoice, choose_ports
from agent.launch.supervisor import Child, Stop, Supervisor
from agent.protocol.keystore import KeyFileError, Keystore
from agent.sim.config import MAX_READY_AFTER_S

#: Shutdown order: sensors and agents before the simulator they are connected to.
STAGE_SIMULATOR, STAGE_AGENT, STAGE_SENSOR = 0, 1, 2
#: The simulator prints this line once every socket of it is open.
SIMULATOR_READY = "control "
#: How long the simulator may take to open its sockets.
SIMULATOR_START_S = 60.0
#: Sim seconds a launched vehicle takes to get a position estimate and accept an arm, unless its
#: fleet entry sets ``ready_after_s``: seconds, where the firmware (and the simulator's default)
#: takes 35-40, so a demo fleet is ready at once.
DEFAULT_READY_AFTER_S = 3.0


def add_fleet_arguments(parser: argparse.ArgumentParser) -> None:
    """The launcher's options (also accepted by ``./fleetdeck run``)."""
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "-c", "--config", metavar="FLEET.yml", help="fleet file: a list of {simulator, fleetman} entries"
    )
    source.add_argument("-n", type=int, metavar="N", help="N drones a few metres apart (default 1)")
    parser.add_argument(
        "--speedup", type=float, default=1.0, help="simulated time per wall second (default 1)"
    )
    parser.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4", help="default px4")
    parser.add_argument("--sensor", action="store_true", help="also run a temperature sensor per drone")
    parser.add_argument("--seed", type=int, help="simulator random seed")
    parser.add_argument(
        "--udp-base",
        type=int,
        help="UDP port of vehicle 0's agent (default 14540, or the next free block if taken)",
    )
    parser.add_argument(
        "--tcp-base",
        type=int,
        help="ArduPilot TCP port of vehicle 0 (default 5760, or the next free block if taken)",
    )
    parser.add_argument("--control-port", type=int, help="simulator fault-injection port (JSON lines)")
    parser.add_argument(
        "--ready-after",
        type=float,
        default=DEFAULT_READY_AFTER_S,
        metavar="S",
        help=f"sim seconds before a vehicle can arm, unless its fleet entry says (default "
        f"{DEFAULT_READY_AFTER_S:g}; the firmware takes 35-40)",
    )
    parser.add_argument("--workdir", type=Path, help="where to write the generated configs (default: temp)")
    parser.add_argument(
        "--keystore",
        type=Path,
        help="keystore of the ground's keys and the drones' (agent/protocol/keystore.py), created as "
        "needed; give the bridge's (FLEETDECK_KEYSTORE) for it to know this fleet (default: "
        "WORKDIR/keys, a keystore of its own)",
    )
    parser.add_argument("--grace", type=float, default=10.0, help="seconds a child gets to stop (default 10)")


def check_fleet_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if args.n is not None and args.n < 1:
        parser.error(f"-n: must be at least 1, not {args.n}")
    if not 0 < args.speedup <= 1000:
        parser.error(f"--speedup: must be in (0, 1000], not {args.speedup:g}")
    if not 0 <= args.ready_after <= MAX_READY_AFTER_S:
        parser.error(f"--ready-after: must be in [0, {MAX_READY_AFTER_S:g}] s, not {args.ready_after:g}")


def make_plan(args: argparse.Namespace) -> tuple[FleetPlan, PortChoice]:
    """The fleet of ``-c``/``-n``, on the ports :func:`~agent.launch.ports.choose_ports` picks."""

    def plan(udp_base: int | None, tcp_base: int | None) -> FleetPlan:
        options: dict[str, Any] = {"default_autopilot": args.autopilot}
        options |= {k: v for k, v in (("udp_base", udp_base), ("tcp_base", tcp_base)) if v is not None}
        if args.config:
            return plan_from_file(args.config, **options)
        return plan_default(args.n or 1, **options)

    first = plan(args.udp_base, args.tcp_base)  # validates the file and the port ranges
    ports = choose_ports(len(first.drones), args.udp_base, args.tcp_base)
    if (ports.udp_base, ports.tcp_base) == (first.udp_base, first.tcp_base):
        return first, ports
    return plan(ports.udp_base, ports.tcp_base), ports


@dataclass(frozen=True)
class PreparedFleet:
    """What :func:`start_fleet` needs: the plan and the files written for it."""

    plan: FleetPlan
    ports: PortChoice
    configs: WrittenConfigs
    workdir: Path
    args: argparse.Namespace


def prepare_fleet(args: argparse.Namespace, workdir: Path) -> PreparedFleet:
    """Plan the fleet and write its files; raises :class:`LaunchError` before anything runs."""
    plan, ports = make_plan(args)
    workdir = workdir.resolve()  # the children may run from another directory
    keystore = Keystore((args.keystore or workdir / "keys").resolve())
    try:
        configs = write_configs(plan, workdir, args.sensor, keystore)
    except KeyFileError as exc:
        raise LaunchError(f"--keystore: {exc}") from None
    return PreparedFleet(plan, ports, configs, workdir, args)


def simulator_child(fleet: PreparedFleet) -> Child:
    args, plan = fleet.args, fleet.plan
    argv = [sys.executable, "-m", "agent.sim", "-c", str(fleet.configs.simulator)]
    argv += [
        "--speedup",
        f"{args.speedup:g}",
        "--udp-base",
        str(plan.udp_base),
        "--tcp-base",
        str(plan.tcp_base),
        "--ready-after",
        f"{args.ready_after:g}",
    ]
    if args.seed is not None:
        argv += ["--seed", str(args.seed)]
    if args.control_port is not None:
        argv += ["--control-port", str(args.control_port)]
    return Child("sim", argv, STAGE_SIMULATOR, ready=SIMULATOR_READY, hold_signals=True)


def drone_children(fleet: PreparedFleet) -> list[Child]:
    """Each drone's agent, and its sensor with ``--sensor``; both handle their stop signals."""
    python, children = sys.executable, []
    for drone in fleet.plan.drones:
        argv = [python, "-m", "agent", drone.drone_id, "-c", str(fleet.configs.agents[drone.drone_id])]
        children.append(Child(drone.drone_id, argv, STAGE_AGENT, hold_signals=True))
        if fleet.args.sensor:
            config = fleet.configs.sensors[drone.drone_id]
            argv = [python, "-m", "agent.sensors.temperature", "-c", str(config)]
            children.append(Child(f"{drone.drone_id}.temp", argv, STAGE_SENSOR, hold_signals=True))
    return children


def start_fleet(supervisor: Supervisor, fleet: PreparedFleet, stop: Stop) -> None:
    """Start the simulator, and once it listens the agents and sensors; print what runs where.
    Raises :class:`~agent.launch.supervisor.StartFailed` when the simulator cannot start."""
    for line in fleet.plan.warnings:
        supervisor.say(f"warning: {line}")
    for line in fleet.ports.notes:
        supervisor.say(line)
    sim = supervisor.start_ready(simulator_child(fleet), stop, SIMULATOR_START_S)
    if stop.is_set():
        return
    drones = [supervisor.start(child) for child in drone_children(fleet)]
    supervisor.say(
        f"{len(fleet.plan.drones)} drone(s), speed-up {fleet.args.speedup:g}x, configs in {fleet.workdir}"
    )
    for line in table(fleet, {c.name: c for c in [sim, *drones]}):
        supervisor.say(line)


def table(fleet: PreparedFleet, children: dict[str, Child]) -> list[str]:
    """The "what runs where" table printed at start."""
    plan = fleet.plan
    rows = [("DRONE", "AUTOPILOT", "FLIGHT CONTROLLER", "PROCESS", "PID")]
    rows.append(
        ("-", "-", f"udp {plan.udp_base}+i, tcp {plan.tcp_base}+10i", "simulator", str(children["sim"].pid))
    )
    for d in plan.drones:
        rows.append((d.drone_id, d.autopilot, d.fc_port, "agent", str(children[d.drone_id].pid)))
        sensor = children.get(f"{d.drone_id}.temp")
        if sensor is not None:
            rows.append((d.drone_id, "", d.sensor_topic, "temperature sensor", str(sensor.pid)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows]
