"""Turns of any size go the way asked, on both autopilots, through ROS 2 against the real simulator.

Both firmwares turn the shortest way to an absolute heading, so ``turn deg=270`` sent as one
heading would rotate 90 degrees the other way. The simulator reports how far the vehicle really
rotated (``yaw_turned_deg``, clockwise positive, unwrapped), which is what is checked.
"""

from __future__ import annotations

import pytest

from tests.support.fleet import flying_stack

DRONE = "drone01"


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_turns_beyond_half_a_circle_rotate_the_asked_way_and_finish_after_the_whole_turn(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        takeoff = probe.send(DRONE, "takeoff", alt=5)
        probe.wait_state(takeoff, "finish", 60)
        for degrees in (270, -270, 720):
            before = sim.truth()
            turn = probe.send(DRONE, "turn", deg=degrees)
            probe.wait_state(turn, "finish", 90)
            after = sim.truth()
            rotated = after["yaw_turned_deg"] - before["yaw_turned_deg"]
            assert rotated == pytest.approx(degrees, abs=3), (degrees, rotated)
            assert probe.states_of(turn) == ["start", "finish"]
