"""Every verb against the real stack: bridge, agents and simulated PX4 vehicles (4x), checked
against the simulator's ground truth."""

from __future__ import annotations

import pytest

from missions.engine.api import Cause, MissionStatus
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import run
from tests.support.fleet import distance_m

DRONES = 2
SUCCESS = (MissionStatus.FINISHED, Cause.SUCCESS)


def numbers(text: str) -> list[float]:
    return [
        float(word)
        for word in text.replace(",", " ").split()
        if word.replace(".", "", 1).lstrip("-").isdigit()
    ]


def test_arm_takeoff_move_land_flies_the_drone_and_finishes(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 4 * m)
        log("up", d.position.relative_alt.m)
        start = d.position
        move(d, forward=10 * m, right=5 * m, speed=4 * m / s)
        log("moved", distance(start, d).m, bearing(start, d).deg)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    up, moved = numbers(rec.texts("main")[0]), numbers(rec.texts("main")[1])
    assert up[0] == pytest.approx(4, abs=1.0)  # read from telemetry up to 200 ms (0.8 s simulated) old
    assert moved[0] == pytest.approx((10**2 + 5**2) ** 0.5, abs=1.0)
    assert moved[1] == pytest.approx(26.6, abs=6)  # the drone faced north: forward 10, right 5
    truth = fleet.sim("drone01").truth()
    assert truth["relative_alt"] < 0.5, truth
    assert rec.drone_updates[-1] == {"active": [], "used": ["drone01"]}
    assert fleet.view("drone01").drone.mission_id is None


def test_move_to_a_place_at_a_height_or_an_altitude_and_to_coordinates(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 3 * m)
        goal = d.target(15 * m, 90 * deg)
        move(d, to=goal, height=6 * m, speed=5 * m / s)
        log("at", distance(d, goal).m, d.position.relative_alt.m)
        move(d, lat=goal.lat, lon=goal.lon, alt=d.home.alt + 4 * m)
        log("down", d.position.relative_alt.m)
        back = d.home
        move(d, to={"lat": back.lat, "lon": back.lon}, yaw=None)
        log("back", distance(d, back).m)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    at, down, back = (numbers(t) for t in rec.texts("main"))
    assert at[0] < 1.0 and at[1] == pytest.approx(6, abs=0.6)
    assert down[0] == pytest.approx(4, abs=0.8)
    assert back[0] < 1.0


def test_an_altitude_below_home_is_refused_before_it_is_sent(fleet: FlyingFleet) -> None:
    outcome, _ = run(
        'd = assign("drone01")\nmove(d, lat=d.home.lat, lon=d.home.lon, alt=2 * m)\n', fleet.client
    )
    assert (outcome.cause, outcome.line) == (Cause.CMD_PARSE, 2), outcome
    assert "below the drone's home" in (outcome.detail or "") and "use height=" in (outcome.detail or "")


def test_turn_by_an_angle_to_a_heading_and_to_another_drone(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d, other = assign("drone01", "drone02")
        arm(d)
        takeoff(d, 3 * m)
        turn(d, to=south)
        log("south", d.heading.deg)
        turn(d, by=-90 * deg)
        log("by", d.heading.deg)
        turn(d, right)
        log("right", d.heading.deg)
        turn(d, to=other)
        log("other", d.heading.deg, bearing(d, other).deg)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    south, by, right, other = (numbers(t) for t in rec.texts("main"))
    # The agent ends a turn within a few degrees of its heading; telemetry trails it a little more.
    assert south[0] == pytest.approx(180, abs=8)
    assert by[0] == pytest.approx(90, abs=8)
    assert right[0] == pytest.approx(180, abs=8)
    assert other[0] == pytest.approx(other[1], abs=8)  # facing the other drone, wherever it is


def test_home_flies_back_and_lands_at_home(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 3 * m)
        move(d, forward=12 * m)
        home(d)
        log("home", distance(d, d.home).m, d.armed)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    assert numbers(rec.texts("main")[0])[0] < 2.0
    truth = fleet.sim("drone01").truth()
    assert truth["relative_alt"] < 0.5, truth


def test_hold_stops_a_move_the_drone_hovers_and_the_move_returns_false(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 3 * m)
        start = d.position
        h = run(lambda: move(d, forward=60 * m, speed=3 * m / s))
        while d.cmd != move:
            wait(d)
        log("moving to", distance(start, d.cmd.target).m)
        sleep(1)
        log("held", hold(d))
        wait(h)
        log("move completed", h.result, "idle", not d.cmd)
        sleep(2)
        stopped_at = distance(start, d).m
        sleep(1)
        log("drift", abs(distance(start, d).m - stopped_at))
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    texts = rec.texts("main")
    assert numbers(texts[0])[0] == pytest.approx(60, abs=1)
    assert texts[1] == "held True"
    assert texts[2] == "move completed False idle True"
    assert numbers(texts[3])[0] < 1.0


def test_the_drone_wrapper_shows_live_data(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone02")
        log(d.id, d.state, d.armed, 0 < d.battery <= 1, d.cmd.name, "temperature" in d.sensor)
        arm(d)
        log(d.armed, d.heading.deg >= 0, d.speed.mps >= 0, d.position.alt == d.home.alt)
        takeoff(d, 3 * m)
        log(d.state, d.position.relative_alt > 2 * m)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    assert rec.texts("main")[0] == "drone02 ready False True None False"
    assert rec.texts("main")[1].startswith("True True True")
    state, above = rec.texts("main")[2].split()
    assert above == "True" and state in ("hold", "active"), (
        state
    )  # PX4 leaves its takeoff mode a moment later


def test_disarm_after_arm(fleet: FlyingFleet) -> None:
    outcome, rec = run('d = assign("drone01")\narm(d)\nlog(d.armed)\ndisarm(d)\nlog(d.armed)\n', fleet.client)
    assert (outcome.status, outcome.cause) == SUCCESS, outcome
    assert rec.texts("main") == ["True", "False"]


def test_velocity_setpoints_fly_offboard_until_stopped(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 3 * m)
        start = d.position
        velocity_body(d, forward=2 * m / s)
        sleep(1.5)
        log("offboard", d.cmd.name)
        stop_offboard(d)
        log("flew", distance(start, d).m)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    assert rec.texts("main")[0] == "offboard velocity_body"
    assert numbers(rec.texts("main")[1])[0] > 2.0


def test_a_command_the_drone_refuses_fails_the_mission_with_its_reason_and_line(fleet: FlyingFleet) -> None:
    outcome, rec = run('d = assign("drone01")\ntakeoff(d)\nlog("never")\n', fleet.client)
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.CMD_EXEC, 2), outcome
    assert outcome.detail == "drone01 could not takeoff: disarmed"
    assert "never" not in rec.texts()
    assert fleet.sim("drone01").truth()["armed"] is False
    assert distance_m(0, 0, 0, 0) == 0


def test_position_setpoints_from_home_and_velocity_setpoints(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 3 * m)
        position_ned(d, north=8 * m, east=0 * m, down=-5 * m)
        log("at", distance(d.home, d).m, bearing(d.home, d).deg, d.position.relative_alt.m)
        before = d.position
        velocity_ned(d, east=2 * m / s)
        sleep(1.5)
        log("drifted", bearing(before, d).deg)
        hold(d)
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, rec.texts())
    at, drifted = (numbers(t) for t in rec.texts("main"))
    assert at[0] == pytest.approx(8, abs=1.0), at  # metres from home, wherever the drone took off
    assert at[1] < 10 or at[1] > 350, at
    assert at[2] == pytest.approx(5, abs=1.0), at
    assert drifted[0] == pytest.approx(90, abs=25)
