"""The real simulator (``python -m agent.sim``) for the drivers' integration tests: the shared
process helper of tests/support, at a higher speed-up since no ROS 2 sits in between."""

from __future__ import annotations

import time
from collections.abc import Callable

from agent.mavlink.vehicle import VehicleState
from tests.support.fleet import Simulator

SPEEDUP = 10.0


def start_simulator(autopilot: str, *, speedup: float = SPEEDUP, seed: int = 1) -> Simulator:
    """The real simulator with one vehicle, on free loopback ports (both transports)."""
    return Simulator([autopilot], speedup=speedup, seed=seed)


def wait_for(
    get_state: Callable[[], VehicleState],
    predicate: Callable[[VehicleState], bool],
    timeout_s: float,
    what: str,
) -> VehicleState:
    deadline = time.monotonic() + timeout_s
    state = get_state()
    while time.monotonic() < deadline:
        state = get_state()
        if predicate(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last state {state}")
