"""Geometry between places, checked against an independent haversine (tests/support/fleet.py)."""

from __future__ import annotations

import pytest

from missions.dsl.errors import CommandParseError
from missions.dsl.geo import Coordinates, bearing, distance, point, target
from missions.dsl.units import Angle, Distance, deg, m
from tests.support.fleet import distance_m

ORIGIN = Coordinates(40.6334900, -8.6608150, 10.0)


def test_distance_is_horizontal_and_in_metres() -> None:
    other = Coordinates(40.6344900, -8.6608150, 500.0)
    d = distance(ORIGIN, other)
    assert isinstance(d, Distance)
    assert d.m == pytest.approx(distance_m(ORIGIN.lat, ORIGIN.lon, other.lat, other.lon), rel=1e-3)


def test_target_goes_the_distance_along_the_bearing() -> None:
    p = target(ORIGIN, 100 * m, 90 * deg)
    assert distance_m(ORIGIN.lat, ORIGIN.lon, p.lat, p.lon) == pytest.approx(100, abs=0.05)
    assert bearing(ORIGIN, p).deg == pytest.approx(90, abs=0.01)
    assert p.alt == ORIGIN.alt


def test_a_negative_distance_goes_the_other_way() -> None:
    p = target(ORIGIN, -10 * m, 0)
    assert bearing(ORIGIN, p).deg == pytest.approx(180, abs=0.01)


def test_offsets_follow_the_heading_and_chain() -> None:
    facing_east = Coordinates(ORIGIN.lat, ORIGIN.lon, 10.0, heading=90)
    ahead = facing_east.forward(20 * m)
    assert bearing(facing_east, ahead).deg == pytest.approx(90, abs=0.01)
    left_then_right = facing_east.left(5 * m).right(10 * m)  # net 5 m to the right: south
    assert bearing(facing_east, left_then_right).deg == pytest.approx(180, abs=0.01)
    assert distance(facing_east, left_then_right).m == pytest.approx(5, abs=0.01)
    assert facing_east.up(3 * m).alt == 13 * m


def test_methods_and_functions_agree() -> None:
    other = ORIGIN.target(50, 30 * deg)
    assert ORIGIN.distance(other) == distance(ORIGIN, other)
    assert isinstance(ORIGIN.bearing(other), Angle)


def test_a_mapping_with_lat_and_lon_is_a_place() -> None:
    assert distance({"lat": ORIGIN.lat, "lon": ORIGIN.lon}, ORIGIN).m == pytest.approx(0)
    with pytest.raises(CommandParseError, match="unknown key height"):
        distance({"lat": 1, "lon": 2, "height": 3}, ORIGIN)


def test_a_place_must_be_a_place() -> None:
    with pytest.raises(CommandParseError, match="must be a drone, coordinates or a mapping"):
        distance("drone01", ORIGIN)
    with pytest.raises(CommandParseError, match="lat must be a number of degrees within ±90"):
        point(91, 0)
    with pytest.raises(CommandParseError, match="up/down need coordinates with an altitude"):
        point(1, 2).up(3)


def test_coordinates_cannot_be_changed() -> None:
    with pytest.raises(AttributeError):
        ORIGIN.lat = 0  # type: ignore[misc]
