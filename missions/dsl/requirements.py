"""What ``assign`` asks for, as the supervisor reads it: a drone id, a set of sensors, the drone
closest to a place, or any drone. Pure: turning the mission's arguments into requests."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from typing import Any

from agent.protocol.schemas import DRONE_ID_PATTERN
from missions.dsl.errors import CommandParseError
from missions.dsl.geo import Locatable, as_coordinates
from missions.dsl.units import describe

_DRONE_ID = re.compile(DRONE_ID_PATTERN)
_SENSOR_TYPE = re.compile(r"^[a-z][a-z0-9_]{0,31}(?![\s\S])")
#: Sensor types a mission can name directly (``assign(temperature)``); others with ``sensor("co2")``.
COMMON_SENSORS = ("temperature", "camera", "humidity", "pressure", "gas", "lidar")


class SensorType:
    """A sensor a drone must carry: ``temperature``, or ``sensor("co2")``."""

    __slots__ = ("name",)

    def __init__(self, name: str):
        self.name = name

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SensorType) and other.name == self.name

    def __hash__(self) -> int:
        return hash(self.name)

    def __repr__(self) -> str:
        return self.name


class _Any:
    __slots__ = ()

    def __repr__(self) -> str:
        return "ANY"


ANY = _Any()


def sensor(name: Any) -> SensorType:
    """A sensor type by name (the name a sensor node reports, e.g. ``"co2"``)."""
    if not isinstance(name, str) or not _SENSOR_TYPE.match(name):
        raise CommandParseError(f"sensor: {describe(name)} is not a sensor type (lower case, digits, _)")
    return SensorType(name)


def requirement(value: Any) -> dict[str, Any]:
    """One argument of ``assign`` as a request."""
    if value is ANY:
        return {"kind": "any"}
    if isinstance(value, str):
        if not _DRONE_ID.match(value):
            raise CommandParseError(f"assign: {value!r} is not a drone id")
        return {"kind": "id", "id": value}
    if isinstance(value, SensorType):
        return {"kind": "sensors", "sensors": [value.name]}
    if isinstance(value, list | tuple | set | frozenset):
        return {"kind": "sensors", "sensors": _sensors(value)}
    if isinstance(value, Locatable | Mapping):
        place = as_coordinates(value, "assign: place")
        return {"kind": "near", "lat": place.lat, "lon": place.lon}
    raise CommandParseError(
        f"assign takes a drone id, ANY, a sensor, a list of sensors or a place, not {describe(value)}"
    )


def _sensors(values: Iterable[Any]) -> list[str]:
    names = set()
    for value in values:
        if not isinstance(value, SensorType):
            raise CommandParseError(
                f"assign: a sensor list holds sensors (temperature, sensor('co2')), not {describe(value)}"
            )
        names.add(value.name)
    if not names:
        raise CommandParseError("assign: an empty sensor list asks for nothing (use ANY)")
    return sorted(names)


def requirements(args: tuple[Any, ...], lat: Any, lon: Any) -> list[dict[str, Any]]:
    """Every argument of ``assign``, with ``lat=``/``lon=`` as one more (a place)."""
    found = [requirement(value) for value in args]
    if (lat is None) != (lon is None):
        raise CommandParseError("assign: give both lat and lon, or neither")
    if lat is not None:
        found.append(requirement({"lat": lat, "lon": lon}))
    if not found:
        raise CommandParseError("assign: say which drone (an id, ANY, a sensor, a list of sensors, lat/lon)")
    return found
