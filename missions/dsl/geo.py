"""Coordinates and the geometry between them: distance, bearing, target, relative offsets.

A :class:`Coordinates` is a WGS84 point with an optional altitude above mean sea level, and the
heading its relative offsets (``left``, ``forward`` …) are measured from: a drone's position carries
the drone's heading, so ``d.left(5 * m).right(10 * m)`` is where the drone would be after flying those
legs without turning. Distances are horizontal (great-circle): "within 5 m of the start" means on the
map, whatever the altitudes. The formulas are the agent's (:mod:`agent.geo`), so the ground and the
drone agree on where a target is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from agent import geo
from missions.dsl.errors import CommandParseError
from missions.dsl.units import Angle, Distance, describe, is_number, to_degrees, to_metres


class Locatable:
    """Something with a place: a drone (where it is now), a command (its target), coordinates."""

    __slots__ = ()

    def _locate(self) -> Coordinates:
        raise NotImplementedError

    def distance(self, other: Any) -> Distance:
        """Horizontal distance to ``other`` (a drone, coordinates, a command, a home)."""
        return distance(self, other)

    def bearing(self, other: Any) -> Angle:
        """Bearing from here to ``other``, clockwise from North."""
        return bearing(self, other)

    def target(self, dist: Any, angle: Any) -> Coordinates:
        """The point ``dist`` away along the absolute bearing ``angle``."""
        return target(self, dist, angle)

    def forward(self, dist: Any) -> Coordinates:
        return self._locate().offset(forward=to_metres(dist, "forward"))

    def backward(self, dist: Any) -> Coordinates:
        return self._locate().offset(forward=-to_metres(dist, "backward"))

    def right(self, dist: Any) -> Coordinates:
        return self._locate().offset(right=to_metres(dist, "right"))

    def left(self, dist: Any) -> Coordinates:
        return self._locate().offset(right=-to_metres(dist, "left"))

    def up(self, dist: Any) -> Coordinates:
        return self._locate().offset(up=to_metres(dist, "up"))

    def down(self, dist: Any) -> Coordinates:
        return self._locate().offset(up=-to_metres(dist, "down"))


class Coordinates(Locatable):
    """A point: ``lat``/``lon`` in degrees, ``alt`` (a distance above mean sea level, or None),
    ``relative_alt`` (above the drone's home, for a drone's position), and ``heading`` (degrees) the
    relative offsets start from."""

    __slots__ = ("_alt", "_heading", "_lat", "_lon", "_relative_alt")
    # Set once, in __init__ (instances are immutable).
    _lat: float
    _lon: float
    _alt: float | None
    _heading: float
    _relative_alt: float | None

    def __init__(
        self,
        lat: Any,
        lon: Any,
        alt: Any = None,
        *,
        heading: float = 0.0,
        relative_alt: float | None = None,
    ):
        for name, value, bound in (("lat", lat, 90), ("lon", lon, 180)):
            if not is_number(value) or not math.isfinite(value) or abs(value) > bound:
                raise CommandParseError(
                    f"{name} must be a number of degrees within ±{bound}, not {describe(value)}"
                )
        fields = {
            "_lat": float(lat),
            "_lon": float(lon),
            "_alt": None if alt is None else to_metres(alt, "alt"),
            "_heading": geo.normalize_deg(heading),
            "_relative_alt": relative_alt,
        }
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("coordinates cannot be changed")

    @property
    def lat(self) -> float:
        return self._lat

    @property
    def lon(self) -> float:
        return self._lon

    @property
    def alt(self) -> Distance | None:
        """Altitude above mean sea level."""
        return None if self._alt is None else Distance(self._alt)

    @property
    def relative_alt(self) -> Distance | None:
        """Altitude above the drone's home (a drone's position only)."""
        return None if self._relative_alt is None else Distance(self._relative_alt)

    @property
    def heading(self) -> Angle:
        return Angle(self._heading)

    def _locate(self) -> Coordinates:
        return self

    def alt_m(self) -> float | None:
        return self._alt

    def offset(self, *, forward: float = 0.0, right: float = 0.0, up: float = 0.0) -> Coordinates:
        """The point ``forward``/``right``/``up`` metres away, relative to this point's heading."""
        north, east = geo.body_to_ned(right, forward, self._heading)
        lat, lon = self._lat, self._lon
        if north or east:
            lat, lon = geo.destination(
                lat, lon, math.degrees(math.atan2(east, north)), math.hypot(north, east)
            )
        alt = None if self._alt is None else self._alt + up
        if self._alt is None and up:
            raise CommandParseError("up/down need coordinates with an altitude")
        relative = None if self._relative_alt is None else self._relative_alt + up
        return Coordinates(lat, lon, alt, heading=self._heading, relative_alt=relative)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Coordinates) and (self._lat, self._lon, self._alt) == (
            other._lat,
            other._lon,
            other._alt,
        )

    def __hash__(self) -> int:
        return hash((self._lat, self._lon, self._alt))

    def __repr__(self) -> str:
        alt = "" if self._alt is None else f", alt={self._alt:.2f} m"
        return f"Coordinates(lat={self._lat:.7f}, lon={self._lon:.7f}{alt})"


def point(lat: Any, lon: Any, alt: Any = None) -> Coordinates:
    """Coordinates a mission writes: ``point(40.6342, -8.6614)``, ``alt`` above mean sea level."""
    return Coordinates(lat, lon, alt)


def as_coordinates(value: Any, what: str) -> Coordinates:
    """``value`` as coordinates: a drone, coordinates, a command with a target, a home, or a
    mapping with ``lat``/``lon`` (and ``alt``); else cmd_parse naming ``what``."""
    if isinstance(value, Locatable):
        return value._locate()
    if isinstance(value, Mapping) and "lat" in value and "lon" in value:
        extra = set(value) - {"lat", "lon", "alt"}
        if extra:
            raise CommandParseError(
                f"{what}: unknown key {', '.join(sorted(map(str, extra)))} in coordinates"
            )
        return Coordinates(value["lat"], value["lon"], value.get("alt"))
    raise CommandParseError(
        f"{what} must be a drone, coordinates or a mapping with lat and lon, not {describe(value)}"
    )


def distance(a: Any, b: Any) -> Distance:
    """Horizontal great-circle distance between two places."""
    p, q = as_coordinates(a, "distance: first place"), as_coordinates(b, "distance: second place")
    return Distance(geo.haversine_m(p.lat, p.lon, q.lat, q.lon))


def bearing(a: Any, b: Any) -> Angle:
    """Initial bearing from ``a`` to ``b``, clockwise from North, in [0, 360)."""
    p, q = as_coordinates(a, "bearing: from"), as_coordinates(b, "bearing: to")
    return Angle(geo.bearing_deg(p.lat, p.lon, q.lat, q.lon))


def target(origin: Any, dist: Any, angle: Any) -> Coordinates:
    """The point ``dist`` from ``origin`` along the absolute bearing ``angle`` (same altitude)."""
    p = as_coordinates(origin, "target: origin")
    metres, degrees = to_metres(dist, "target: distance"), to_degrees(angle, "target: bearing")
    if metres < 0:
        metres, degrees = -metres, degrees + 180
    lat, lon = geo.destination(p.lat, p.lon, degrees, metres)
    return Coordinates(lat, lon, p.alt_m(), heading=p.heading.deg, relative_alt=p._relative_alt)
