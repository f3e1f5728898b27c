"""The Procfile and options of ``./fleetdeck run`` (webapp/run.py); the full run is tested end to end
in tests/test_run_command.py."""

from __future__ import annotations

import shlex

import pytest

from webapp.run import DEFAULT_FLEET, parse_args, procfile


def commands(text: str) -> dict[str, list[str]]:
    return {name: shlex.split(rest) for name, rest in (line.split(": ", 1) for line in text.splitlines())}


def test_it_runs_web_bridge_worker_and_fleet_each_under_exec() -> None:
    lines = commands(procfile("127.0.0.1", 8123, ["-n", "2", "-c", "my fleet.yml"]))
    assert list(lines) == ["web", "bridge", "worker", "fleet"]
    assert all(argv[0] == "exec" for argv in lines.values())
    assert lines["web"][-5:] == ["-b", "127.0.0.1", "-p", "8123", "webapp.asgi:application"]
    assert lines["bridge"][-2:] == ["manage.py", "fleet_bridge"]
    assert "--concurrency" in lines["worker"]
    assert lines["fleet"][-6:] == ["-n", "2", "-c", "my fleet.yml", "--grace", "4"]


def test_the_fleet_stops_within_honchos_kill_delay_unless_told_otherwise() -> None:
    assert commands(procfile("h", 1, ["--grace", "2"]))["fleet"][-2:] == ["--grace", "2"]


def test_without_a_fleet_there_is_no_fleet_process() -> None:
    assert "fleet" not in commands(procfile("127.0.0.1", 8000, None))


def test_options_it_does_not_know_go_to_the_launcher() -> None:
    args, fleet = parse_args(["--port", "9000", "-n", "5", "--speedup", "10"])
    assert args.port == 9000
    assert fleet == ["-n", "5", "--speedup", "10"]
    assert parse_args([])[1] == DEFAULT_FLEET


def test_it_refuses_a_port_that_is_not_one() -> None:
    with pytest.raises(SystemExit):
        parse_args(["--port", "70000"])
