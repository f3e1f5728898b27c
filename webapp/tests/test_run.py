"""The processes and options of ``./fleetdeck run`` (webapp/run.py); the full run is tested end to end
in tests/test_run_command.py."""

from __future__ import annotations

import pytest

from agent.launch.fleet import STAGE_AGENT, STAGE_SENSOR, STAGE_SIMULATOR
from webapp.run import DEFAULT_FLEET, ground_children, parse_args, parse_fleet_args


def test_it_runs_web_bridge_and_worker_as_programs_not_through_a_shell() -> None:
    children = {child.name: child for child in ground_children("127.0.0.1", 8123)}
    assert list(children) == ["web", "bridge", "worker"]
    assert children["web"].argv[1:] == [
        "-m", "daphne", "-b", "127.0.0.1", "-p", "8123", "webapp.asgi:application"
    ]  # fmt: skip
    assert children["bridge"].argv[-2:] == ["manage.py", "fleet_bridge"]
    assert "--concurrency" in children["worker"].argv
    assert all(child.restart for child in children.values())


def test_it_stops_web_and_worker_first_then_the_fleet_then_the_bridge() -> None:
    stages = {child.name: child.stage for child in ground_children("127.0.0.1", 8123)}
    fleet = [STAGE_SENSOR, STAGE_AGENT, STAGE_SIMULATOR]
    assert stages["web"] > stages["worker"] > max(fleet)
    assert min(fleet) > stages["bridge"]


def test_options_it_does_not_know_go_to_the_launcher() -> None:
    args, fleet = parse_args(["--port", "9000", "-n", "5", "--speedup", "10"])
    assert args.port == 9000
    assert fleet == ["-n", "5", "--speedup", "10"]
    assert parse_args([])[1] == DEFAULT_FLEET
    fleet_args = parse_fleet_args(fleet)
    assert (fleet_args.n, fleet_args.speedup, fleet_args.udp_base) == (5, 10.0, None)


def test_it_refuses_a_port_that_is_not_one() -> None:
    with pytest.raises(SystemExit):
        parse_args(["--port", "70000"])


def test_it_refuses_a_fleet_option_the_launcher_refuses(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        parse_fleet_args(["-n", "0"])
    assert exit_.value.code == 2
    assert "-n: must be at least 1, not 0" in capsys.readouterr().err
