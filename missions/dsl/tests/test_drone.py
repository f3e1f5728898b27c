"""The pieces of the drone wrapper that are pure: the current command and its comparisons with
verbs (``d.cmd == move``), its target, and the sensor readings."""

from __future__ import annotations

import pytest

from missions.dsl.drone import CurrentCommand, Sensors, Verb
from missions.dsl.errors import MissionFailure
from missions.dsl.geo import Coordinates
from missions.dsl.units import Distance

move = Verb("move", lambda: None, frozenset({"move", "goto"}))
home = Verb("home", lambda: None, frozenset({"return"}))
GOING = {"name": "goto", "description": "Go to …", "params": {"lat": 40.1, "lon": -8.2, "alt": 20.0}}


def test_a_command_equals_the_verb_that_sends_it() -> None:
    going = CurrentCommand("drone01", GOING)
    assert going == move and going != home
    assert move == going  # either side
    assert CurrentCommand("drone01", {"name": "return"}) == home
    assert going == "goto"


def test_no_command_is_falsy_and_equal_to_none() -> None:
    idle = CurrentCommand("drone01", None)
    assert not idle and idle == None and idle != move  # noqa: E711 -- the comparison under test


def test_the_target_of_a_move_is_a_place_and_of_a_takeoff_an_altitude() -> None:
    target = CurrentCommand("drone01", GOING).target
    assert target == Coordinates(40.1, -8.2, 20.0)
    assert CurrentCommand("drone01", GOING).distance(Coordinates(40.1, -8.2)).m == pytest.approx(0)
    assert CurrentCommand("drone01", {"name": "takeoff", "params": {"alt": 3.0}}).target == Distance(3)


def test_a_command_without_a_place_cannot_be_measured_from() -> None:
    with pytest.raises(MissionFailure, match=r"drone01's current command \(land\) has no target place"):
        CurrentCommand("drone01", {"name": "land"}).distance(Coordinates(0, 0))


def test_reading_a_sensor_the_drone_does_not_report_is_a_sensor_failure() -> None:
    sensors = Sensors("drone01", {"temperature": 21.5})
    assert sensors.temperature == 21.5 and "temperature" in sensors and "gas" not in sensors
    with pytest.raises(
        MissionFailure, match=r"drone01 has no gas reading .*it reports: temperature"
    ) as caught:
        _ = sensors.gas
    assert caught.value.cause == "sensor"
