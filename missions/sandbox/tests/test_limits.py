"""Each limit ends the mission that breaks it, with the cause naming the limit, and only that one:
a well-behaved mission running at the same time finishes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from fleet.client import FleetClient
from missions.engine.api import Cause, MissionStatus, Outcome
from missions.engine.tests.support import Run

NEIGHBOUR = """
for i in range(5):
    log("neighbour", i)
    sleep(0.2)
"""


@contextmanager
def beside_a_neighbour(fleet: FleetClient) -> Iterator[None]:
    """A mission that must finish whatever the other one does."""
    neighbour = Run(NEIGHBOUR, fleet)
    yield
    outcome = neighbour.wait(120)
    assert (outcome.status, outcome.cause) == (MissionStatus.FINISHED, Cause.SUCCESS), outcome
    assert neighbour.recorder.texts() == [f"neighbour {i}" for i in range(5)]


def bomb(source: str, fleet: FleetClient, **limits: float) -> Outcome:
    with beside_a_neighbour(fleet):
        outcome = Run(source, fleet, limits=limits).wait(120)
    return outcome


def test_an_endless_loop_ends_at_the_cpu_limit(bare_fleet: FleetClient) -> None:
    outcome = bomb("while True:\n    pass\n", bare_fleet, cpu_s=1.5)
    assert (outcome.status, outcome.cause) == (MissionStatus.FAILED, Cause.CPU_LIMIT), outcome
    assert "1.5 CPU seconds" in (outcome.detail or "")


def test_a_memory_bomb_ends_at_the_memory_limit(bare_fleet: FleetClient) -> None:
    outcome = bomb('x = "a" * (4 * 1024 ** 3)\n', bare_fleet)
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.MEMORY_LIMIT, 1), (
        outcome
    )
    assert outcome.detail == "the mission ran out of its 512 MiB of memory"


def test_memory_eaten_bit_by_bit_ends_at_the_memory_limit(bare_fleet: FleetClient) -> None:
    outcome = bomb('hoard = []\nwhile True:\n    hoard.append("x" * 1000000)\n', bare_fleet)
    assert (outcome.status, outcome.cause) == (MissionStatus.FAILED, Cause.MEMORY_LIMIT), outcome


def test_a_recursion_bomb_ends_at_the_recursion_limit(bare_fleet: FleetClient) -> None:
    outcome = bomb("def deeper(n):\n    return deeper(n + 1)\ndeeper(0)\n", bare_fleet)
    assert (outcome.status, outcome.cause, outcome.line) == (
        MissionStatus.FAILED,
        Cause.RECURSION_LIMIT,
        2,
    ), outcome


def test_a_subroutine_bomb_ends_at_the_subroutine_limit(bare_fleet: FleetClient) -> None:
    outcome = bomb("while True:\n    run(lambda: sleep(60))\n", bare_fleet, max_subroutines=20)
    assert (outcome.status, outcome.cause, outcome.line) == (
        MissionStatus.FAILED,
        Cause.SUBROUTINE_LIMIT,
        2,
    ), outcome
    assert "more than 20 subroutines" in (outcome.detail or "")


def test_subroutines_starting_subroutines_end_at_the_subroutine_limit(bare_fleet: FleetClient) -> None:
    source = "def spawn():\n    run(spawn, spawn)\n    sleep(60)\nspawn()\n"
    outcome = bomb(source, bare_fleet, max_subroutines=30)
    assert (outcome.status, outcome.cause) == (MissionStatus.FAILED, Cause.SUBROUTINE_LIMIT), outcome


def test_a_huge_log_loop_ends_at_the_log_limit(bare_fleet: FleetClient) -> None:
    mission = Run('while True:\n    log("x" * 1000)\n', bare_fleet, limits={"max_log_bytes": 50_000})
    with beside_a_neighbour(bare_fleet):
        outcome = mission.wait(120)
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.LOG_LIMIT, 2), (
        outcome
    )
    assert sum(len(t) for t in mission.recorder.texts("main")) <= 50_000


def test_a_mission_past_its_wall_clock_limit_ends(bare_fleet: FleetClient) -> None:
    outcome = bomb("sleep(600)\n", bare_fleet, wall_s=1.0)
    assert (outcome.status, outcome.cause) == (MissionStatus.FAILED, Cause.WALL_LIMIT), outcome
