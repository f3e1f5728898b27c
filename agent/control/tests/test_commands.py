"""Every command of docs/messages.md and the statuses it produces (docs/reference.md)."""

from __future__ import annotations

import math
from typing import Any

import pytest

from agent import geo
from agent.control.tests.fakes import HOME, Rig
from agent.mavlink.driver import GlobalTarget, Setpoint
from agent.mavlink.vehicle import GlobalPosition


@pytest.fixture
def rig() -> Rig:
    return Rig()


def test_it_reports_connect_at_the_first_tick(rig: Rig) -> None:
    assert rig.published[0]["component"] == "system"
    assert rig.published[0]["state"] == "connect"


def test_it_rejects_takeoff_while_disarmed(rig: Rig) -> None:
    rig.send("takeoff", cmdId="t1")
    assert rig.states() == [("takeoff", "failure")]
    assert rig.last()["reason"] == "disarmed"
    assert rig.last()["cmdId"] == "t1"
    assert "takeoff" not in rig.fc.names()


def test_it_arms_and_echoes_the_cmd_id(rig: Rig) -> None:
    rig.send("arm", cmdId="a1")
    assert rig.states() == [("arm", "success")]
    assert rig.last()["cmdId"] == "a1"
    assert rig.fc.state().armed


def test_arm_failure_carries_the_autopilot_reason(rig: Rig) -> None:
    rig.fc.reject["arm"] = "PreArm: GPS not healthy"
    rig.send("arm")
    assert rig.states() == [("arm", "failure")]
    assert rig.last()["reason"] == "PreArm: GPS not healthy"


def test_takeoff_starts_with_its_altitude_and_finishes_within_the_acceptance_radius(rig: Rig) -> None:
    rig.send("arm")
    rig.send("takeoff", alt=10, cmdId="t")
    assert rig.fc.calls[-1] == ("takeoff", (10.0,))
    assert rig.last()["state"] == "start"
    assert rig.last()["altitude"] == 10.0
    rig.fc.climb(9.0)
    rig.tick()
    assert rig.states()[-1] == ("takeoff", "start")
    rig.fc.climb(9.6)
    rig.tick()
    assert rig.states() == [("arm", "success"), ("takeoff", "start"), ("takeoff", "finish")]
    assert rig.last()["cmdId"] == "t"


def test_takeoff_without_alt_uses_the_configured_altitude(rig: Rig) -> None:
    rig.send("arm")
    rig.send("takeoff")
    assert rig.fc.calls[-1] == ("takeoff", (3.0,))
    assert rig.last()["altitude"] == 3.0


def test_land_finishes_at_the_disarm_after_touchdown(rig: Rig) -> None:
    rig.flying()
    rig.send("land", cmdId="l")
    rig.tick()
    assert rig.take() == [("land", "start")]
    rig.fc.touch_down(disarm=False)
    rig.tick(2.0)
    assert rig.take() == []
    rig.fc.set(armed=False)
    rig.tick()
    assert rig.take() == [("system", "disarm"), ("land", "finish")]


def test_land_finishes_after_a_while_on_the_ground_when_the_autopilot_never_disarms(rig: Rig) -> None:
    rig.flying()
    rig.send("land")
    rig.take()
    rig.fc.touch_down(disarm=False)
    rig.tick()
    rig.tick(9.0)
    assert rig.take() == []
    rig.tick(1.0)
    assert rig.take() == [("land", "finish")]


def test_land_reports_the_automatic_disarm_before_it_finishes(rig: Rig) -> None:
    rig.flying()
    rig.send("land")
    rig.take()
    rig.fc.climb(0.0)
    rig.fc.set(armed=False, landed_state="on_ground")
    rig.tick()
    assert rig.take() == [("system", "disarm"), ("land", "finish")]


def test_return_starts_with_its_altitude_and_finishes_once_landed(rig: Rig) -> None:
    rig.flying()
    rig.send("return", alt=20)
    assert rig.fc.calls[-1] == ("return_to_launch", (20.0,))
    assert rig.last()["altitude"] == 20.0
    rig.tick()
    assert rig.take() == [("return", "start")]
    rig.fc.touch_down()
    rig.tick()
    # The agent asked for the return, so the disarm at its end is the autopilot's own.
    assert rig.take() == [("system", "disarm"), ("return", "finish")]


def test_return_without_alt_uses_the_configured_return_altitude() -> None:
    rig = Rig(returnAltitude=25.0)
    rig.flying()
    rig.send("return")
    assert rig.fc.calls[-1] == ("return_to_launch", (25.0,))


def test_return_while_disarmed_on_the_ground_fails_clearly(rig: Rig) -> None:
    rig.send("return")
    assert rig.states() == [("return", "failure")]
    assert rig.last()["reason"] == "disarmed on the ground"


def test_goto_reports_its_target_coords_and_finishes_within_the_radius(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.633579, lon=-8.660825, alt=10.56, speed=3, cmdId="g")
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    assert (target.lat_deg, target.lon_deg, target.alt_amsl_m, target.speed_mps) == (
        40.633579,
        -8.660825,
        10.56,
        3.0,
    )
    assert rig.last()["coords"] == {"lat": 40.633579, "lon": -8.660825, "alt": 10.56}
    rig.fc.fly_to(geo.offset_ned(HOME, 9.0, 0.0, -2.36))
    rig.tick()
    assert rig.states()[-1] == ("goto", "start")
    rig.fc.fly_to(geo.offset_ned(target_position := _pos(target), 0.3, 0.0, 0.2))
    assert geo.distance_3d_m(rig.fc.state().position, target_position) < 0.5  # type: ignore[arg-type]
    rig.tick()
    assert rig.take() == [("goto", "start"), ("goto", "finish")]


def _pos(target: GlobalTarget) -> GlobalPosition:
    return GlobalPosition(target.lat_deg, target.lon_deg, target.alt_amsl_m)


def test_goto_without_alt_keeps_the_altitude_and_without_yaw_keeps_the_heading(rig: Rig) -> None:
    rig.flying(5.0, heading_deg=123.0)
    rig.send("goto", lat=40.6340, lon=-8.6605)
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    assert target.alt_amsl_m == pytest.approx(HOME.alt_amsl_m + 5.0)
    assert target.yaw_deg == 123.0
    assert target.speed_mps == 5.0  # maxSpeed


def test_goto_with_yaw_null_faces_the_target(rig: Rig) -> None:
    rig.flying()
    east = rig.offset(0.0, 50.0)
    rig.send("goto", lat=east.lat_deg, lon=east.lon_deg, yaw=None)
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    assert target.yaw_deg == pytest.approx(90.0, abs=0.01)


def test_goto_with_a_yaw_flies_that_yaw(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.6340, lon=-8.6605, yaw=-90)
    assert rig.fc.calls[-1][1][0].yaw_deg == 270.0


def test_goto_below_the_home_altitude_is_refused(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.6340, lon=-8.6605, alt=5.0)
    assert rig.states() == [("goto", "failure")]
    assert "below the home altitude" in rig.last()["reason"]
    assert "goto" not in rig.fc.names()


def test_a_new_goto_cancels_the_running_goto(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.6340, lon=-8.6605, cmdId="g1")
    rig.send("goto", lat=40.6345, lon=-8.6604, cmdId="g2")
    assert [m["cmdId"] for m in rig.published] == ["g1", "g1", "g2"]
    assert rig.take() == [("goto", "start"), ("goto", "cancel"), ("goto", "start")]
    assert rig.core.running is not None and rig.core.running.command.cmd_id == "g2"


def test_move_goes_right_forward_and_up_relative_to_the_heading(rig: Rig) -> None:
    rig.flying(heading_deg=90.0)  # facing East: forward is East, right is South
    start = rig.fc.state().position
    assert start is not None
    rig.send("move", x=20, y=10, z=3, cmdId="m")
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    north, east, down = geo.ned_between(start, _pos(target))
    assert (north, east, down) == (
        pytest.approx(-20, abs=0.01),
        pytest.approx(10, abs=0.01),
        pytest.approx(-3),
    )
    assert target.yaw_deg == 90.0
    assert rig.take() == [("move", "start")]
    rig.fc.fly_to(_pos(target))
    rig.tick()
    assert rig.take() == [("move", "finish")]


def test_move_below_home_is_refused(rig: Rig) -> None:
    rig.flying(3.0)
    rig.send("move", z=-5)
    assert rig.states() == [("move", "failure")]
    assert "below the home altitude" in rig.last()["reason"]


def test_turn_rotates_relative_to_the_heading_and_finishes_within_two_degrees(rig: Rig) -> None:
    rig.flying(heading_deg=45.0)
    rig.send("turn", deg=45, cmdId="t")
    assert rig.fc.calls[-1] == ("set_heading", (90.0, True))
    rig.fc.set(heading_deg=80.0)
    rig.tick()
    assert rig.take() == [("turn", "start")]
    rig.fc.set(heading_deg=88.5)
    rig.tick()
    assert rig.take() == [("turn", "finish")]


def test_turn_wraps_past_north(rig: Rig) -> None:
    rig.flying(heading_deg=350.0)
    rig.send("turn", deg=40)
    assert rig.fc.calls[-1] == ("set_heading", (pytest.approx(30.0), True))


def headings_sent(rig: Rig) -> list[float]:
    return [round(args[0], 6) for name, args in rig.fc.calls if name == "set_heading"]


def turn_through(rig: Rig, start_deg: float, by_deg: float, step_deg: float = 5.0) -> list[tuple[str, str]]:
    """Rotate the fake vehicle by ``by_deg`` from ``start_deg`` in small steps, ticking as it goes;
    returns the statuses before the last step (which must be the turn's finish)."""
    rotated = 0.0
    while abs(rotated) < abs(by_deg) - 1e-9:
        rotated += math.copysign(min(step_deg, abs(by_deg) - abs(rotated)), by_deg)
        rig.fc.set(heading_deg=geo.normalize_deg(start_deg + rotated))
        rig.tick()
        if abs(rotated) < abs(by_deg) - 2.5:
            assert ("turn", "finish") not in rig.states(), f"finished after {rotated} of {by_deg} deg"
    return rig.take()


@pytest.mark.parametrize(
    ("by_deg", "expected"),
    [
        (270, [90.0, 180.0, 270.0]),
        (-270, [270.0, 180.0, 90.0]),
        (720, [120.0, 240.0, 0.0, 120.0, 240.0, 0.0]),
        (100, [100.0]),
    ],
)
def test_a_turn_goes_the_asked_way_in_steps_the_autopilot_cannot_shortcut(rig: Rig, by_deg, expected) -> None:
    rig.flying(heading_deg=0.0)
    rig.send("turn", deg=by_deg)
    assert headings_sent(rig) == [expected[0]]
    assert all(args[1] is (by_deg > 0) for name, args in rig.fc.calls if name == "set_heading")
    statuses = turn_through(rig, 0.0, by_deg)
    assert headings_sent(rig) == expected
    assert statuses[-1] == ("turn", "finish")


def test_a_full_turn_does_not_finish_where_it_starts(rig: Rig) -> None:
    rig.flying(heading_deg=30.0)
    rig.send("turn", deg=360)
    rig.tick()
    rig.tick()
    assert rig.take() == [("turn", "start")]
    assert turn_through(rig, 30.0, 360)[-1] == ("turn", "finish")


def test_a_refused_turn_step_ends_the_turn_with_the_reason(rig: Rig) -> None:
    rig.flying(heading_deg=0.0)
    rig.send("turn", deg=270)
    rig.take()
    rig.fc.reject["set_heading"] = "denied by autopilot (MAV_RESULT_FAILED)"
    rig.fc.set(heading_deg=80.0)
    rig.tick()
    assert rig.take() == [("turn", "cancel")]
    assert "turn step refused: denied" in rig.last()["reason"]
    assert rig.core.running is None


def test_cancel_holds_cancels_the_running_command_and_succeeds(rig: Rig) -> None:
    rig.flying()
    rig.send("land", cmdId="l")
    rig.send("cancel", cmdId="c")
    assert rig.take() == [("land", "start"), ("land", "cancel"), ("cancel", "success")]
    assert rig.fc.names()[-1] == "hold"
    assert rig.core.running is None


def test_cancel_failure_leaves_the_running_command_running(rig: Rig) -> None:
    rig.flying()
    rig.send("land")
    rig.fc.reject["hold"] = "denied"
    rig.send("cancel")
    assert rig.take() == [("land", "start"), ("cancel", "failure")]
    assert rig.core.running is not None and rig.core.running.name == "land"


def test_start_and_stop_offboard_succeed(rig: Rig) -> None:
    rig.flying()
    rig.send("start_offboard")
    rig.tick()
    rig.send("stop_offboard")
    rig.tick()
    assert rig.take() == [("start_offboard", "success"), ("stop_offboard", "success")]
    assert rig.fc.names()[-2:] == ["start_offboard", "stop_offboard"]


def test_an_offboard_command_starts_offboard_automatically(rig: Rig) -> None:
    rig.flying()
    rig.send("velocity_ned", north=10, east=-10)
    name, (setpoint,) = rig.fc.calls[-1]
    assert name == "start_offboard"
    assert setpoint == Setpoint(kind="velocity_ned", north_mps=10.0, east_mps=-10.0)
    rig.tick()
    rig.send("velocity_body", forward=20, yaw=30)
    name, (setpoint,) = rig.fc.calls[-1]
    assert name == "set_setpoint"
    assert (setpoint.forward_mps, setpoint.yaw_rate_dps) == (20.0, 30.0)
    assert rig.take() == [("velocity_ned", "start"), ("velocity_ned", "stop"), ("velocity_body", "start")]


@pytest.mark.parametrize(
    ("cmd", "params", "fields"),
    [
        ("attitude", {"roll": 5, "pitch": -5, "yaw": 90, "thrust": 0.6}, {"roll_deg": 5.0, "thrust": 0.6}),
        ("attitude_rate", {"roll": 10, "yaw": -20, "thrust": 0.5}, {"yaw_rate_dps": -20.0}),
        ("velocity_ned", {"down": -1, "yaw": 180}, {"down_mps": -1.0, "yaw_deg": 180.0}),
    ],
)
def test_each_offboard_command_sends_its_setpoint_in_its_units(
    rig: Rig, cmd: str, params: dict[str, Any], fields: dict[str, float]
) -> None:
    rig.flying()
    rig.send(cmd, **params)
    setpoint: Setpoint = rig.fc.calls[-1][1][0]
    assert setpoint.kind == cmd
    assert {k: getattr(setpoint, k) for k in fields} == fields
    assert rig.states() == [(cmd, "start")]


def test_stop_offboard_stops_the_running_velocity_command(rig: Rig) -> None:
    rig.flying()
    rig.send("velocity_ned", north=2, cmdId="v")
    rig.tick()
    rig.send("stop_offboard")
    rig.tick()
    assert rig.take() == [("velocity_ned", "start"), ("velocity_ned", "stop"), ("stop_offboard", "success")]
    assert rig.core.counters["errors"] == 0


def test_position_ned_finishes_at_its_target_relative_to_home(rig: Rig) -> None:
    rig.flying()
    rig.send("position_ned", north=10, east=5, down=-4)
    start = rig.last()
    assert start["state"] == "start"
    expected = geo.offset_ned(HOME, 10, 5, -4)
    assert start["coords"]["lat"] == pytest.approx(expected.lat_deg)
    assert start["coords"]["alt"] == pytest.approx(HOME.alt_amsl_m + 4)
    rig.fc.fly_to(expected)
    rig.tick()
    assert rig.take() == [("position_ned", "start"), ("position_ned", "finish")]


def test_position_ned_is_cancelled_not_stopped_by_a_new_command(rig: Rig) -> None:
    rig.flying()
    rig.send("position_ned", north=10)
    rig.send("cancel")
    assert rig.take() == [("position_ned", "start"), ("position_ned", "cancel"), ("cancel", "success")]


def test_disarm_succeeds_without_a_system_disarm(rig: Rig) -> None:
    rig.send("arm")
    rig.tick()
    rig.send("disarm", cmdId="d")
    rig.tick()
    assert rig.states() == [("arm", "success"), ("disarm", "success")]


def test_every_command_but_arm_needs_the_drone_armed(rig: Rig) -> None:
    cases: list[tuple[str, dict[str, Any]]] = [
        ("land", {}),
        ("goto", {"lat": 40.6, "lon": -8.6}),
        ("move", {"y": 1}),
        ("turn", {"deg": 10}),
        ("cancel", {}),
        ("start_offboard", {}),
        ("velocity_ned", {"north": 1}),
    ]
    for cmd, params in cases:
        rig.send(cmd, **params)
        assert rig.last()["state"] == "failure", cmd
        assert rig.last()["reason"] == "disarmed", cmd
    assert rig.fc.calls == []


def test_commands_while_the_flight_controller_is_disconnected_fail(rig: Rig) -> None:
    rig.fc.set(connected=False)
    rig.send("arm", cmdId="a")
    assert rig.last()["state"] == "failure"
    assert rig.last()["reason"] == "flight controller disconnected"
    assert rig.last()["cmdId"] == "a"


def test_speed_is_the_configured_maximum_when_omitted() -> None:
    rig = Rig(maxSpeed=2.5)
    rig.flying()
    rig.send("move", y=10)
    assert rig.fc.calls[-1][1][0].speed_mps == 2.5
    assert not math.isnan(rig.fc.calls[-1][1][0].lat_deg)


def test_a_move_after_a_takeoff_starts_at_the_takeoff_altitude_not_where_the_climb_finished(rig: Rig) -> None:
    rig.send("arm")
    rig.send("takeoff", alt=3)
    rig.fc.climb(2.55)  # within the 0.5 m acceptance radius: the takeoff finishes here
    rig.tick()
    assert rig.take()[-1] == ("takeoff", "finish")
    rig.send("move", y=10)
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    assert target.alt_amsl_m == pytest.approx(HOME.alt_amsl_m + 3.0)


def test_relative_moves_start_from_the_last_target_reached_so_errors_do_not_add_up(rig: Rig) -> None:
    rig.flying(3.0, heading_deg=90.0)
    targets: list[GlobalPosition] = []
    for _ in range(3):
        rig.send("move", y=10, z=3)
        target: GlobalTarget = rig.fc.calls[-1][1][0]
        targets.append(_pos(target))
        # The drone arrives 0.4 m short and 0.4 m low, within the acceptance radius, facing 88.5.
        rig.fc.fly_to(geo.offset_ned(_pos(target), 0.0, -0.3, 0.25))
        rig.fc.set(heading_deg=88.5)
        rig.tick()
        assert rig.take()[-1] == ("move", "finish")
    start = targets[0]
    for i, reached in enumerate(targets[1:], start=1):
        north, east, down = geo.ned_between(start, reached)
        assert (north, east, down) == (
            pytest.approx(0, abs=0.01),
            pytest.approx(10 * i, abs=0.01),
            pytest.approx(-3 * i, abs=0.01),
        )


def test_a_turn_after_a_turn_starts_from_the_heading_asked_for(rig: Rig) -> None:
    rig.flying(heading_deg=0.0)
    rig.send("turn", deg=90)
    rig.fc.set(heading_deg=88.5)
    rig.tick()
    assert rig.take()[-2:] == [("turn", "start"), ("turn", "finish")]
    rig.send("turn", deg=90)
    assert rig.fc.calls[-1] == ("set_heading", (180.0, True))


def test_after_a_cancel_a_move_starts_where_the_drone_is(rig: Rig) -> None:
    rig.flying(3.0)
    rig.send("move", y=50)
    rig.fc.fly_to(rig.offset(20.0, 0.0))  # stopped on the way
    rig.send("cancel")
    rig.send("move", y=10)
    target: GlobalTarget = rig.fc.calls[-1][1][0]
    position = rig.fc.state().position
    assert position is not None
    north, _east, _down = geo.ned_between(position, _pos(target))
    assert north == pytest.approx(10, abs=0.01)
