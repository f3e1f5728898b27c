"""Fixtures of the drivers' tests: the real simulator and a flight controller connected to it."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from agent.mavlink.driver import FlightController
from agent.mavlink.factory import open_flight_controller
from agent.mavlink.tests.simulator import Simulator, start_simulator

Flight = tuple[Simulator, FlightController]


@pytest.fixture
def fly() -> Iterator[Callable[..., Flight]]:
    """``fly(autopilot, transport, **simulator options)``: a simulator and a connected driver,
    both stopped after the test."""
    made: list[Flight] = []

    def connect(autopilot: str, transport: str, **options: Any) -> Flight:
        sim = start_simulator(autopilot, **options)
        fc = open_flight_controller(sim.url(transport))
        made.append((sim, fc))
        fc.start()
        assert fc.wait_connected(15.0), f"no {autopilot} heartbeat over {transport}"
        return sim, fc

    yield connect
    for sim, fc in made:
        fc.close()
        sim.stop()


@pytest.fixture
def flight(request: pytest.FixtureRequest, fly: Callable[..., Flight]) -> Flight:
    """Parametrised indirectly with (autopilot, transport)."""
    autopilot, transport = request.param
    return fly(autopilot, transport)
