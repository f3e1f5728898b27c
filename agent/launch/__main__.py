"""``python -m agent.launch [-c FLEET.yml | -n N] [--speedup X] [--autopilot px4|ardupilot] [--sensor]``

Starts one simulator process for the whole fleet, one agent per drone and, with ``--sensor``, one
temperature sensor per drone; prints what runs where; forwards their output; stops everything on
Ctrl-C or SIGTERM. Exit status: 0 after a requested stop, 1 when a child died on its own, 2 for a
bad fleet file or option.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from agent.launch.plan import (
    DEFAULT_TCP_BASE,
    DEFAULT_UDP_BASE,
    FleetPlan,
    LaunchError,
    plan_default,
    plan_from_file,
    write_configs,
)
from agent.launch.supervisor import Child, Supervisor
from agent.ros_env import apply_defaults
from agent.sim.config import MAX_READY_AFTER_S

#: Shutdown order: sensors and agents before the simulator they are connected to.
STAGE_SIMULATOR, STAGE_AGENT, STAGE_SENSOR = 0, 1, 2
#: Sim seconds a launched vehicle takes to get a position estimate and accept an arm, unless its
#: fleet entry sets ``ready_after_s``: seconds, where the firmware (and the simulator's default)
#: takes 35-40, so a demo fleet is ready at once.
DEFAULT_READY_AFTER_S = 3.0


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m agent.launch", description=__doc__.splitlines()[2])
    source = parser.add_mutually_exclusive_group()
    source.add_argument("-c", "--config", metavar="FLEET.yml", help="fleet file shaped like seed Example 27")
    source.add_argument("-n", type=int, metavar="N", help="N drones a few metres apart (default 1)")
    parser.add_argument(
        "--speedup", type=float, default=1.0, help="simulated time per wall second (default 1)"
    )
    parser.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4", help="default px4")
    parser.add_argument("--sensor", action="store_true", help="also run a temperature sensor per drone")
    parser.add_argument("--seed", type=int, help="simulator random seed")
    parser.add_argument("--udp-base", type=int, default=DEFAULT_UDP_BASE, help="PX4 UDP port of vehicle 0")
    parser.add_argument(
        "--tcp-base", type=int, default=DEFAULT_TCP_BASE, help="ArduPilot TCP port of vehicle 0"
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
    parser.add_argument("--grace", type=float, default=10.0, help="seconds a child gets to stop (default 10)")
    args = parser.parse_args(argv)
    if args.n is not None and args.n < 1:
        parser.error(f"-n: must be at least 1, not {args.n}")
    if not 0 < args.speedup <= 1000:
        parser.error(f"--speedup: must be in (0, 1000], not {args.speedup:g}")
    if not 0 <= args.ready_after <= MAX_READY_AFTER_S:
        parser.error(f"--ready-after: must be in [0, {MAX_READY_AFTER_S:g}] s, not {args.ready_after:g}")
    return args


def make_plan(args: argparse.Namespace) -> FleetPlan:
    options = {"default_autopilot": args.autopilot, "udp_base": args.udp_base, "tcp_base": args.tcp_base}
    if args.config:
        return plan_from_file(args.config, **options)
    return plan_default(args.n or 1, **options)


def table(plan: FleetPlan, children: dict[str, Child], sensors: bool) -> list[str]:
    """The "what runs where" table printed at start."""
    rows = [("DRONE", "AUTOPILOT", "FLIGHT CONTROLLER", "PROCESS", "PID")]
    rows.append(
        ("-", "-", f"udp {plan.udp_base}+i, tcp {plan.tcp_base}+10i", "simulator", str(children["sim"].pid))
    )
    for d in plan.drones:
        rows.append((d.drone_id, d.autopilot, d.fc_port, "agent", str(children[d.drone_id].pid)))
        if sensors:
            sensor = children[f"{d.drone_id}.temp"]
            rows.append((d.drone_id, "", d.sensor_topic, "temperature sensor", str(sensor.pid)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows]


def run(args: argparse.Namespace, plan: FleetPlan, workdir: Path) -> int:
    configs = write_configs(plan, workdir, args.sensor)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    apply_defaults(env)
    supervisor = Supervisor(grace_s=args.grace, env=env)
    for warning in plan.warnings:
        supervisor.say(f"launcher: warning: {warning}")

    stop = threading.Event()

    def request_stop(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)

    python = sys.executable
    sim_argv = [python, "-m", "agent.sim", "-c", str(configs.simulator), "--speedup", f"{args.speedup:g}"]
    sim_argv += ["--udp-base", str(plan.udp_base), "--tcp-base", str(plan.tcp_base)]
    sim_argv += ["--ready-after", f"{args.ready_after:g}"]
    if args.seed is not None:
        sim_argv += ["--seed", str(args.seed)]
    if args.control_port is not None:
        sim_argv += ["--control-port", str(args.control_port)]

    children: dict[str, Child] = {}
    children["sim"] = supervisor.start(Child("sim", sim_argv, STAGE_SIMULATOR))
    for drone in plan.drones:
        argv = [python, "-m", "agent", drone.drone_id, "-c", str(configs.agents[drone.drone_id])]
        children[drone.drone_id] = supervisor.start(Child(drone.drone_id, argv, STAGE_AGENT))
        if args.sensor:
            name = f"{drone.drone_id}.temp"
            argv = [python, "-m", "agent.sensors.temperature", "-c", str(configs.sensors[drone.drone_id])]
            children[name] = supervisor.start(Child(name, argv, STAGE_SENSOR))

    supervisor.say(f"launcher: {len(plan.drones)} drone(s), speed-up {args.speedup:g}x, configs in {workdir}")
    for line in table(plan, children, args.sensor):
        supervisor.say(f"launcher: {line}")
    supervisor.say("launcher: press Ctrl-C to stop")

    died = supervisor.wait(stop)
    if died is not None:
        status = died.process.returncode if died.process is not None else None
        supervisor.say(
            f"launcher: {died.name} (pid {died.pid}) exited with status {status}; stopping the fleet"
        )
    else:
        supervisor.say("launcher: stopping the fleet")
    statuses = supervisor.stop_all()
    summary = ", ".join(f"{name} {status}" for name, status in statuses.items())
    supervisor.say(f"launcher: stopped ({summary})")
    return 1 if died is not None else 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        plan = make_plan(args)
    except LaunchError as exc:
        sys.stderr.write(f"launcher: {exc}\n")
        return 2
    if args.workdir is not None:
        return run(args, plan, args.workdir)
    with tempfile.TemporaryDirectory(prefix="fleetdeck-launch-") as workdir:
        return run(args, plan, Path(workdir))


if __name__ == "__main__":
    sys.exit(main())
