"""Units as types: what combines, what is refused, and how errors name the argument."""

from __future__ import annotations

import math

import pytest

from missions.dsl.errors import CommandParseError, UnitError
from missions.dsl.units import (
    Angle,
    AngularSpeed,
    Distance,
    Duration,
    Speed,
    cm,
    deg,
    east,
    h,
    km,
    m,
    min,
    north,
    rad,
    s,
    to_degrees,
    to_metres,
    to_mps,
    to_seconds,
    west,
)


def test_distances_add_up_across_their_units() -> None:
    total = 3 * m + 20 * cm + 1 * km
    assert isinstance(total, Distance)
    assert total.m == pytest.approx(1003.2)
    assert total.cm == pytest.approx(100320)


def test_a_distance_over_a_duration_is_a_speed() -> None:
    speed = 10 * m / s
    assert isinstance(speed, Speed)
    assert speed.mps == 10
    assert (36 * km / h).mps == pytest.approx(10)
    assert (2 * m / s) * (3 * s) == 6 * m
    assert (3 * s) * (2 * m / s) == 6 * m


def test_an_angle_over_a_duration_is_an_angular_speed() -> None:
    rate = 90 * deg / s
    assert isinstance(rate, AngularSpeed)
    assert rate.dps == 90


def test_radians_and_degrees_are_one_kind() -> None:
    # Arithmetic is typed as the base Quantity (north + 45 * deg is an Angle, not a Heading):
    # isinstance narrows each result to the kind whose units it reads.
    in_rad, in_deg, apart = math.pi * rad, 180 * deg, west - east
    assert isinstance(in_rad, Angle) and isinstance(in_deg, Angle) and isinstance(apart, Angle)
    assert in_rad.deg == pytest.approx(180)
    assert in_deg.rad == pytest.approx(math.pi)
    assert isinstance(north + 45 * deg, Angle)
    assert apart.deg == 180


def test_minutes_are_a_unit_and_min_is_still_callable() -> None:
    two_minutes = 2 * min
    assert isinstance(two_minutes, Duration)
    assert two_minutes.s == 120
    assert min(3, 1, 2) == 1


def test_a_bare_number_counts_in_the_base_unit() -> None:
    assert 5 * m + 2 == 7 * m
    assert 5 * m > 4
    assert to_metres(12, "takeoff: alt") == 12.0
    assert to_degrees(90, "turn: by") == 90.0
    assert to_seconds(2.5, "sleep") == 2.5
    assert to_mps(3, "move: speed") == 3.0


def test_mixing_units_in_arithmetic_is_an_error_naming_both() -> None:
    with pytest.raises(UnitError, match=r"cannot add 2 s \(a duration\) and a distance \(3 m\)"):
        _ = 3 * m + 2 * s
    with pytest.raises(UnitError, match="cannot multiply a distance"):
        _ = (3 * m) * (2 * m)
    with pytest.raises(UnitError, match="cannot compare"):
        _ = 3 * m < 3 * deg


def test_a_quantity_is_never_silently_a_float() -> None:
    with pytest.raises(UnitError, match=r"write a.deg or a.rad"):
        math.sin(45 * deg)


def test_a_wrong_unit_for_an_argument_names_the_argument() -> None:
    with pytest.raises(CommandParseError, match=r"move: forward must be a distance \(e.g. 5 \* m\), not 3 s"):
        to_metres(3 * s, "move: forward")
    with pytest.raises(CommandParseError, match="sleep must be a duration"):
        to_seconds(3 * m, "sleep")
    with pytest.raises(CommandParseError, match=r"True \(a boolean\)"):
        to_metres(True, "takeoff: alt")
    with pytest.raises(CommandParseError, match="finite"):
        to_metres(float("nan"), "move: up")


def test_dividing_by_zero_names_the_quantity() -> None:
    with pytest.raises(ZeroDivisionError, match="3 m divided by a zero duration"):
        _ = 3 * m / (0 * s)


def test_quantities_cannot_be_changed() -> None:
    d = 3 * m
    with pytest.raises(AttributeError):
        d.value = 4  # type: ignore[misc]
