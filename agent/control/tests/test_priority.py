"""The command priority rules of docs/agent.md: replace, queue during a takeoff, refuse during land/return."""

from __future__ import annotations

from typing import Any

import pytest

from agent.control.tests.fakes import Rig


@pytest.fixture
def rig() -> Rig:
    rig = Rig()
    rig.send("arm")
    rig.send("takeoff", alt=10, cmdId="t")
    rig.fc.climb(2.0)
    rig.tick()
    rig.take()
    return rig


def test_a_goto_during_takeoff_is_queued_and_starts_at_95_percent(rig: Rig) -> None:
    rig.send("goto", lat=40.6340, lon=-8.6605, cmdId="g")
    assert rig.take() == [("goto", "queued")]
    assert "goto" not in rig.fc.names()
    rig.fc.climb(9.4)
    rig.tick()
    assert rig.take() == []
    rig.fc.climb(9.5)
    rig.tick()
    assert rig.take() == [("takeoff", "finish"), ("goto", "start")]
    assert rig.last()["cmdId"] == "g"
    assert rig.fc.names()[-1] == "goto"


def test_the_last_queued_goto_wins_and_the_earlier_one_is_cancelled(rig: Rig) -> None:
    rig.send("goto", lat=40.6340, lon=-8.6605, cmdId="g1")
    rig.send("move", y=10, cmdId="m2")
    assert rig.take() == [("goto", "queued"), ("goto", "cancel"), ("move", "queued")]
    rig.fc.climb(10.0)
    rig.tick()
    assert rig.take() == [("takeoff", "finish"), ("move", "start")]
    assert rig.last()["cmdId"] == "m2"
    assert [n for n in rig.fc.names() if n == "goto"] == ["goto"]


def test_a_goto_after_the_takeoff_reached_95_percent_finishes_it_and_starts(rig: Rig) -> None:
    rig.fc.climb(9.6)
    rig.send("goto", lat=40.6340, lon=-8.6605)
    assert rig.take() == [("takeoff", "finish"), ("goto", "start")]


def test_a_queued_move_is_computed_from_where_the_takeoff_ends(rig: Rig) -> None:
    rig.send("move", y=10)
    rig.fc.set(heading_deg=90.0)
    rig.fc.climb(10.0)
    rig.tick()
    target = rig.fc.calls[-1][1][0]
    home = rig.fc.state().home
    assert home is not None
    assert target.lon_deg > home.lon_deg  # forward is East once facing 90
    assert target.alt_amsl_m == pytest.approx(home.alt_amsl_m + 10.0)


def test_land_during_takeoff_cancels_it_and_the_queued_goto(rig: Rig) -> None:
    rig.send("goto", lat=40.6340, lon=-8.6605)
    rig.send("land")
    assert rig.take() == [("goto", "queued"), ("goto", "cancel"), ("takeoff", "cancel"), ("land", "start")]


@pytest.mark.parametrize("blocking", ["land", "return"])
@pytest.mark.parametrize(("cmd", "params"), [("goto", {"lat": 40.634, "lon": -8.66}), ("move", {"y": 5})])
def test_goto_and_move_are_refused_during_land_and_return(
    rig: Rig, blocking: str, cmd: str, params: dict[str, Any]
) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send(blocking)
    rig.take()
    rig.send(cmd, cmdId="x", **params)
    assert rig.take() == [(cmd, "failure")]
    assert rig.last()["reason"].startswith("refused while")
    assert rig.core.running is not None and rig.core.running.name == blocking


def test_goto_is_refused_during_an_automatic_return(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.fc.set(flight_mode="return_to_launch")
    rig.tick()
    rig.take()
    rig.send("goto", lat=40.634, lon=-8.66)
    assert rig.take() == [("goto", "failure")]


def test_return_is_accepted_during_land_and_cancels_it(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send("land")
    rig.send("return")
    assert rig.take() == [("takeoff", "finish"), ("land", "start"), ("land", "cancel"), ("return", "start")]


def test_return_during_takeoff_cancels_the_takeoff(rig: Rig) -> None:
    rig.send("return", cmdId="r")
    assert rig.take() == [("takeoff", "cancel"), ("return", "start")]


def test_a_new_takeoff_cancels_the_running_one(rig: Rig) -> None:
    rig.send("takeoff", alt=20, cmdId="t2")
    assert [m["cmdId"] for m in rig.published] == ["t", "t2"]
    assert rig.take() == [("takeoff", "cancel"), ("takeoff", "start")]


def test_a_turn_cancels_a_running_goto(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.send("turn", deg=90)
    assert rig.take() == [("takeoff", "finish"), ("goto", "start"), ("goto", "cancel"), ("turn", "start")]


def test_a_goto_stops_a_running_velocity_command(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send("velocity_ned", north=3)
    rig.send("goto", lat=40.634, lon=-8.66)
    assert rig.take() == [
        ("takeoff", "finish"),
        ("velocity_ned", "start"),
        ("velocity_ned", "stop"),
        ("goto", "start"),
    ]
    rig.tick()
    # The agent left offboard itself: no system stop_offboard.
    assert rig.take() == []


def test_a_refused_command_leaves_the_running_one_alone(rig: Rig) -> None:
    rig.fc.reject["land"] = "denied"
    rig.send("land")
    assert rig.take() == [("land", "failure")]
    assert rig.core.running is not None and rig.core.running.name == "takeoff"


def test_disarm_in_the_air_is_left_to_the_autopilot(rig: Rig) -> None:
    rig.fc.reject["disarm"] = "denied: in air"
    rig.send("disarm")
    assert rig.take() == [("disarm", "failure")]
    assert rig.last()["reason"] == "denied: in air"
    rig.fc.set(armed=False)
    rig.tick()
    # A disarm that the agent did not get is the autopilot's own: reported as such.
    assert rig.take() == [("system", "disarm"), ("takeoff", "cancel")]


def test_a_goto_right_after_cancelling_a_landing_is_not_refused(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send("land")
    rig.tick()
    rig.send("cancel")
    rig.fc.set(flight_mode="land")  # the heartbeat showing the hold has not arrived yet
    rig.send("goto", lat=40.634, lon=-8.66)
    assert rig.take()[-1] == ("goto", "start")


def test_after_landing_the_drone_is_no_longer_landing(rig: Rig) -> None:
    rig.fc.climb(10.0)
    rig.tick()
    rig.send("land")
    rig.fc.touch_down(disarm=True)
    rig.tick()
    rig.take()
    rig.send("arm")
    rig.send("takeoff", alt=5)
    rig.fc.climb(5.0)
    rig.tick()
    rig.send("goto", lat=40.634, lon=-8.66)
    assert rig.take() == [("arm", "success"), ("takeoff", "start"), ("takeoff", "finish"), ("goto", "start")]
