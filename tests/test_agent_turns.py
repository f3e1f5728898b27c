"""Turns of any size go the way asked, on both autopilots, through ROS 2 against the real simulator.

Both firmwares turn the shortest way to an absolute heading, so ``turn deg=270`` sent as one
heading would rotate 90 degrees the other way. The simulator reports how far the vehicle really
rotated (``yaw_turned_deg``, clockwise positive, unwrapped), which is what is checked, between
states where the vehicle has stopped rotating: a turn finishes within 2 degrees of its heading,
while the vehicle still rotates the rest.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from tests.support.fleet import Simulator, flying_stack

DRONE = "drone01"


def settled(sim: Simulator) -> dict[str, Any]:
    """The true state once the vehicle has stopped rotating (under 0.2 degrees in 0.25 s)."""
    last = sim.truth()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        time.sleep(0.25)
        now = sim.truth()
        if abs(now["yaw_turned_deg"] - last["yaw_turned_deg"]) < 0.2:
            return now
        last = now
    raise AssertionError(f"still rotating 30 s after the turn finished: {last}")


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_turns_beyond_half_a_circle_rotate_the_asked_way_and_finish_after_the_whole_turn(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        takeoff = probe.send(DRONE, "takeoff", alt=5)
        probe.wait_state(takeoff, "finish", 60)
        for degrees in (270, -270, 720):
            before = settled(sim)
            turn = probe.send(DRONE, "turn", deg=degrees)
            probe.wait_state(turn, "finish", 90)
            after = settled(sim)
            rotated = after["yaw_turned_deg"] - before["yaw_turned_deg"]
            assert rotated == pytest.approx(degrees, abs=3), (degrees, rotated)
            assert probe.states_of(turn) == ["start", "finish"]
