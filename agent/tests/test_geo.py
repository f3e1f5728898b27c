"""Coordinate utilities against known values."""

from __future__ import annotations

import pytest

from agent import geo
from agent.mavlink.vehicle import GlobalPosition

PARIS = (48.8566, 2.3522)
LONDON = (51.5074, -0.1278)


def test_haversine_gives_the_paris_london_distance() -> None:
    # 343.5 km is the published great-circle distance between the two city centres.
    assert geo.haversine_m(*PARIS, *LONDON) == pytest.approx(343_500, abs=600)


def test_one_degree_of_latitude_is_about_111_km() -> None:
    assert geo.haversine_m(0, 0, 1, 0) == pytest.approx(111_195, abs=1)


def test_bearing_of_the_cardinal_directions() -> None:
    assert geo.bearing_deg(0, 0, 1, 0) == pytest.approx(0)
    assert geo.bearing_deg(0, 0, 0, 1) == pytest.approx(90)
    assert geo.bearing_deg(0, 0, -1, 0) == pytest.approx(180)
    assert geo.bearing_deg(0, 0, 0, -1) == pytest.approx(270)


def test_bearing_from_paris_to_london_is_north_west() -> None:
    assert geo.bearing_deg(*PARIS, *LONDON) == pytest.approx(330.0, abs=1.0)


def test_destination_inverts_bearing_and_distance() -> None:
    lat, lon = geo.destination(40.633490, -8.660815, 57.0, 1234.5)
    assert geo.haversine_m(40.633490, -8.660815, lat, lon) == pytest.approx(1234.5, abs=0.01)
    assert geo.bearing_deg(40.633490, -8.660815, lat, lon) == pytest.approx(57.0, abs=0.01)


def test_destination_wraps_across_the_antimeridian() -> None:
    lat, lon = geo.destination(0.0, 179.9999, 90.0, 100.0)
    assert lon == pytest.approx(-179.9992, abs=1e-4)
    assert lat == pytest.approx(0.0, abs=1e-9)


def test_offset_ned_and_ned_between_are_inverse() -> None:
    origin = GlobalPosition(40.633490, -8.660815, 8.2)
    moved = geo.offset_ned(origin, 10.0, -20.0, -3.0)
    assert moved.lat_deg == pytest.approx(origin.lat_deg + 10.0 / 111_195, abs=1e-8)
    assert moved.alt_amsl_m == pytest.approx(11.2)
    north, east, down = geo.ned_between(origin, moved)
    assert (north, east, down) == (
        pytest.approx(10.0, abs=0.005),
        pytest.approx(-20.0, abs=0.005),
        pytest.approx(-3.0),
    )


def test_body_offsets_rotate_with_the_heading() -> None:
    assert geo.body_to_ned(0, 10, 0) == (pytest.approx(10), pytest.approx(0))
    assert geo.body_to_ned(0, 10, 90) == (pytest.approx(0, abs=1e-9), pytest.approx(10))
    # Facing East, "right" is South.
    assert geo.body_to_ned(10, 0, 90) == (pytest.approx(-10), pytest.approx(0, abs=1e-9))
    assert geo.body_to_ned(10, 0, 180) == (pytest.approx(0, abs=1e-9), pytest.approx(-10))


def test_distance_3d_combines_horizontal_and_vertical() -> None:
    a = GlobalPosition(0, 0, 10)
    b = geo.offset_ned(a, 3.0, 0.0, -4.0)
    assert geo.distance_3d_m(a, b) == pytest.approx(5.0, abs=1e-3)


@pytest.mark.parametrize(("angle", "expected"), [(-90, 270), (720, 0), (360, 0), (359.5, 359.5), (-1e-18, 0)])
def test_normalize_deg(angle: float, expected: float) -> None:
    assert geo.normalize_deg(angle) == pytest.approx(expected)
    assert 0 <= geo.normalize_deg(angle) < 360


def test_angle_difference_takes_the_short_way_round() -> None:
    assert geo.angle_difference_deg(350, 10) == pytest.approx(20)
    assert geo.angle_difference_deg(10, 350) == pytest.approx(-20)
    assert geo.angle_difference_deg(0, 180) == pytest.approx(180)
