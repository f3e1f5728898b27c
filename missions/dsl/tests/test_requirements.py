"""What assign asks the supervisor for."""

from __future__ import annotations

import pytest

from missions.dsl.errors import CommandParseError
from missions.dsl.geo import point
from missions.dsl.requirements import ANY, SensorType, requirements, sensor


def test_each_kind_of_argument_is_its_requirement() -> None:
    temperature, camera = SensorType("temperature"), SensorType("camera")
    wanted = requirements(("drone01", ANY, temperature, [camera, temperature], point(40.1, -8.2)), None, None)
    assert wanted == [
        {"kind": "id", "id": "drone01"},
        {"kind": "any"},
        {"kind": "sensors", "sensors": ["temperature"]},
        {"kind": "sensors", "sensors": ["camera", "temperature"]},
        {"kind": "near", "lat": 40.1, "lon": -8.2},
    ]


def test_lat_and_lon_keywords_are_a_place() -> None:
    assert requirements((), 40.0, -8.0) == [{"kind": "near", "lat": 40.0, "lon": -8.0}]
    with pytest.raises(CommandParseError, match="both lat and lon"):
        requirements((), 40.0, None)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "say which drone"),
        (("drone 01",), "is not a drone id"),
        ((["temperature"],), "a sensor list holds sensors"),
        (([],), "an empty sensor list"),
        ((3,), "assign takes a drone id, ANY"),
    ],
)
def test_a_bad_requirement_is_a_parse_error(args: tuple, message: str) -> None:
    with pytest.raises(CommandParseError, match=message):
        requirements(args, None, None)


def test_sensor_names_are_checked() -> None:
    assert sensor("co2") == SensorType("co2")
    with pytest.raises(CommandParseError, match="is not a sensor type"):
        sensor("CO2!")
