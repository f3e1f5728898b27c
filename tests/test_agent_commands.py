"""Commands, priority rules (docs/agent.md) and bad input, through ROS 2 against the real simulator."""

from __future__ import annotations

import json
import time
from typing import Any

import pytest

from tests.ros_probe import wait_until
from tests.support.fleet import distance_m, flying_stack
from tests.support.present import present

DRONE = "drone01"


def arm_and_take_off(probe, alt: float) -> str:
    arm = probe.send(DRONE, "arm")
    probe.wait_state(arm, "success", 15)
    takeoff = probe.send(DRONE, "takeoff", alt=alt)
    probe.wait_state(takeoff, "start", 10)
    return takeoff


def test_bad_input_gets_a_failure_naming_the_problem_and_never_kills_the_agent(tmp_path):
    with flying_stack(tmp_path, "px4", drone_id=DRONE) as (_sim, agent, probe):
        probe.publish_raw("this is not json")
        probe.publish_raw(json.dumps([1, 2, 3]))
        probe.publish_raw("x" * 70_000)
        cases: dict[str, dict[str, Any]] = {
            "cmd": {"mode": "action", "cmd": "fly"},
            "lat": {"mode": "action", "cmd": "goto", "lon": 10.0},
            "alt": {"mode": "action", "cmd": "takeoff", "alt": -5},
            "altitude": {"mode": "action", "cmd": "takeoff", "altitude": 5},
            "mode": {"mode": "offboard", "cmd": "arm"},
            "thrust": {"mode": "offboard", "cmd": "attitude", "thrust": 3},
        }
        ids = {}
        for field, body in cases.items():
            ids[field] = f"bad-{field}"
            message = {"droneId": DRONE, "timestamp": int(time.time() * 1000), "cmdId": ids[field], **body}
            probe.publish_raw(json.dumps(message))
        out_of_range = {"droneId": DRONE, "timestamp": 1, "cmdId": "bad-range", "mode": "action",
                        "cmd": "goto", "lat": 91.0, "lon": 0.0}  # fmt: skip
        probe.publish_raw(json.dumps(out_of_range))
        probe.publish_raw(
            '{"droneId": "drone01", "timestamp": 1, "cmdId": "bad-nan", "mode": "action", '
            '"cmd": "goto", "lat": NaN, "lon": 0}'
        )
        for field, cmd_id in [*ids.items(), ("lat", "bad-range"), ("lat", "bad-nan")]:
            failure = probe.wait_state(cmd_id, "failure", 10)
            assert field in failure["reason"], failure
        other = probe.send("drone99", "arm")

        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        assert probe.statuses_of(other) == []
        assert agent.proc.poll() is None


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_priority_rules_queue_override_and_reject(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        home = present(probe.latest(DRONE))["home"]
        takeoff = arm_and_take_off(probe, 10)
        # goto during takeoff: queued, and the last one wins.
        early = probe.send(DRONE, "goto", lat=home["lat"] + 0.0001, lon=home["lon"], alt=home["alt"] + 10)
        probe.wait_state(early, "queued", 10)
        target = {"lat": home["lat"] + 0.0002, "lon": home["lon"] + 0.0001, "alt": home["alt"] + 12}
        late = probe.send(DRONE, "goto", **target)
        probe.wait_state(late, "queued", 10)
        probe.wait_state(early, "cancel", 10)
        probe.wait_state(takeoff, "finish", 90)
        probe.wait_state(late, "start", 20)
        probe.wait_state(late, "finish", 90)
        assert probe.states_of(early) == ["queued", "cancel"]
        truth = sim.truth()
        assert distance_m(truth["lat"], truth["lon"], target["lat"], target["lon"]) <= 0.5

        # An offboard command is stopped by a goto that follows it.
        velocity = probe.send(DRONE, "velocity_ned", north=2.0)
        probe.wait_state(velocity, "start", 10)
        wait_until(lambda: sim.truth()["speed"] > 1.0, 20, "the drone to move north")
        back = probe.send(DRONE, "goto", **target)
        probe.wait_state(velocity, "stop", 10)
        probe.wait_state(back, "finish", 90)

        # goto is rejected while landing and while returning; return is always accepted.
        land = probe.send(DRONE, "land")
        probe.wait_state(land, "start", 10)
        during_land = probe.send(DRONE, "goto", **target)
        assert "land" in probe.wait_state(during_land, "failure", 10)["reason"]
        ret = probe.send(DRONE, "return", alt=12)
        probe.wait_state(land, "cancel", 10)
        probe.wait_state(ret, "start", 10)
        during_return = probe.send(DRONE, "goto", **target)
        assert "return" in probe.wait_state(during_return, "failure", 10)["reason"]
        probe.wait_state(ret, "finish", 180)
        wait_until(lambda: sim.truth()["armed"] is False, 15, "the automatic disarm after landing")


def test_offboard_commands_start_offboard_by_themselves_and_stop_on_request(tmp_path):
    with flying_stack(tmp_path, "px4", drone_id=DRONE) as (sim, _agent, probe):
        takeoff = arm_and_take_off(probe, 8)
        probe.wait_state(takeoff, "finish", 60)
        start = sim.truth()

        body = probe.send(DRONE, "velocity_body", forward=2.0, yaw=10.0)
        probe.wait_state(body, "start", 10)
        wait_until(lambda: sim.truth()["mode"].lower().startswith("offboard"), 10, "offboard mode")
        wait_until(lambda: distance_m(start["lat"], start["lon"], sim.truth()["lat"], sim.truth()["lon"]) > 3,
                 20, "the drone to fly forward")  # fmt: skip

        position = probe.send(DRONE, "position_ned", north=0.0, east=0.0, down=-8.0)
        probe.wait_state(body, "stop", 10)
        probe.wait_state(position, "start", 10)
        probe.wait_state(position, "finish", 60)

        stop = probe.send(DRONE, "stop_offboard")
        probe.wait_state(stop, "success", 10)
        wait_until(lambda: not sim.truth()["mode"].lower().startswith("offboard"), 10, "offboard to end")

        turn = probe.send(DRONE, "turn", deg=-90)
        heading = sim.truth()["heading"]
        probe.wait_state(turn, "finish", 60)
        assert (heading - sim.truth()["heading"]) % 360 == pytest.approx(90, abs=3)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_attitude_commands_fly_in_offboard_and_disarm_works_on_the_ground(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        disarm = probe.send(DRONE, "disarm")
        probe.wait_state(disarm, "success", 10)
        wait_until(lambda: sim.truth()["armed"] is False, 10, "the vehicle to disarm")

        takeoff = arm_and_take_off(probe, 8)
        probe.wait_state(takeoff, "finish", 60)
        start = probe.send(DRONE, "start_offboard")
        probe.wait_state(start, "success", 10)
        attitude = probe.send(DRONE, "attitude", roll=0.0, pitch=-5.0, yaw=0.0, thrust=0.5)
        probe.wait_state(attitude, "start", 10)
        rate = probe.send(DRONE, "attitude_rate", yaw=20.0, thrust=0.5)
        probe.wait_state(attitude, "stop", 10)
        probe.wait_state(rate, "start", 10)
        heading = sim.truth()["heading"]
        wait_until(
            lambda: abs((sim.truth()["heading"] - heading + 180) % 360 - 180) > 10, 20, "the drone to yaw"
        )
        stop = probe.send(DRONE, "stop_offboard")
        probe.wait_state(stop, "success", 10)
        probe.wait_state(rate, "stop", 10)
        land = probe.send(DRONE, "land")
        probe.wait_state(land, "finish", 90)
