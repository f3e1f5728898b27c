"""``python -m agent.launch [-c FLEET.yml | -n N] [--speedup X] [--autopilot px4|ardupilot] [--sensor]``

Starts one simulator process for the whole fleet and, once it listens, one agent per drone and,
with ``--sensor``, one temperature sensor per drone; prints what runs where; forwards their output;
restarts a child that dies (with back-off, see :mod:`agent.launch.supervisor`); stops everything on
Ctrl-C or SIGTERM. Exit status: 0 after a requested stop, 1 when the fleet could not start or a
child failed for good, 2 for a bad fleet file, option or port.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from agent.ros_spin import StopRequest


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    from agent.launch.fleet import add_fleet_arguments, check_fleet_arguments

    parser = argparse.ArgumentParser(
        prog="python -m agent.launch", description="A simulated fleet: one simulator, an agent per drone."
    )
    add_fleet_arguments(parser)
    args = parser.parse_args(argv)
    check_fleet_arguments(parser, args)
    return args


def main(argv: list[str] | None = None) -> int:
    with StopRequest() as stop:  # before the imports: see agent.ros_spin
        args = parse_args(argv)
        if args.workdir is not None:
            return launch(args, args.workdir, stop)
        with tempfile.TemporaryDirectory(prefix="fleetdeck-launch-") as workdir:
            return launch(args, Path(workdir), stop)


def launch(args: argparse.Namespace, workdir: Path, stop: StopRequest) -> int:
    from agent.launch.fleet import prepare_fleet, start_fleet
    from agent.launch.plan import LaunchError
    from agent.launch.supervisor import Supervisor
    from agent.ros_env import apply_defaults

    try:
        fleet = prepare_fleet(args, workdir)
    except LaunchError as exc:
        sys.stderr.write(f"launcher: {exc}\n")
        return 2
    apply_defaults()  # inherited by every child
    supervisor = Supervisor(grace_s=args.grace, name="launcher")
    return supervisor.run(lambda: start_fleet(supervisor, fleet, stop), stop, "the fleet")


if __name__ == "__main__":
    sys.exit(main())
