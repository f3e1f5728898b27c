"""Coordinate utilities of the command core: distance, bearing and destination on a sphere.

Spherical-Earth formulas: over the few kilometres a drone flies in one command their error is far
below GPS noise, and they need no geodesy library on the companion computer. Angles are degrees,
clockwise from North; distances are metres; altitudes are metres above mean sea level.
"""

from __future__ import annotations

import math

from agent.mavlink.vehicle import GlobalPosition

#: Mean Earth radius (IUGG), metres.
EARTH_RADIUS_M = 6_371_008.8


def normalize_deg(angle_deg: float) -> float:
    """The same direction as ``angle_deg`` in [0, 360)."""
    result = math.fmod(angle_deg, 360.0)
    if result < 0:
        result += 360.0
    # fmod(-1e-18, 360) + 360 rounds to 360.0 exactly.
    return 0.0 if result >= 360.0 else result


def angle_difference_deg(from_deg: float, to_deg: float) -> float:
    """Signed smallest rotation from ``from_deg`` to ``to_deg``, in (-180, 180]; positive is
    clockwise. Used to decide when a turn has reached its heading."""
    diff = normalize_deg(to_deg - from_deg)
    return diff - 360.0 if diff > 180.0 else diff


def bearing_deg(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Initial bearing from point 1 to point 2 (equation 4.1), in [0, 360)."""
    lat1, lat2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dlon = math.radians(lon2_deg - lon1_deg)
    y = math.sin(dlon) * math.cos(lat2)
    x = math.cos(lat1) * math.sin(lat2) - math.sin(lat1) * math.cos(lat2) * math.cos(dlon)
    return normalize_deg(math.degrees(math.atan2(y, x)))


def haversine_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Great-circle distance between two points (equation 4.2)."""
    lat1, lat2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dlat = lat2 - lat1
    dlon = math.radians(lon2_deg - lon1_deg)
    a = math.sin(dlat / 2) ** 2 + math.cos(lat1) * math.cos(lat2) * math.sin(dlon / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def destination(lat_deg: float, lon_deg: float, bearing: float, distance_m: float) -> tuple[float, float]:
    """The point ``distance_m`` away from the start along ``bearing`` (equation 4.3): (lat, lon)."""
    lat1, lon1 = math.radians(lat_deg), math.radians(lon_deg)
    theta = math.radians(bearing)
    delta = distance_m / EARTH_RADIUS_M
    lat2 = math.asin(math.sin(lat1) * math.cos(delta) + math.cos(lat1) * math.sin(delta) * math.cos(theta))
    lon2 = lon1 + math.atan2(
        math.sin(theta) * math.sin(delta) * math.cos(lat1),
        math.cos(delta) - math.sin(lat1) * math.sin(lat2),
    )
    # Wrap the longitude into [-180, 180).
    lon2_deg = (math.degrees(lon2) + 540.0) % 360.0 - 180.0
    return math.degrees(lat2), lon2_deg


def offset_ned(origin: GlobalPosition, north_m: float, east_m: float, down_m: float = 0.0) -> GlobalPosition:
    """The position ``north_m``/``east_m``/``down_m`` away from ``origin`` (NED offset → lat/lon)."""
    distance = math.hypot(north_m, east_m)
    if distance == 0.0:
        lat, lon = origin.lat_deg, origin.lon_deg
    else:
        lat, lon = destination(
            origin.lat_deg, origin.lon_deg, math.degrees(math.atan2(east_m, north_m)), distance
        )
    return GlobalPosition(lat, lon, origin.alt_amsl_m - down_m)


def body_to_ned(right_m: float, forward_m: float, heading_deg: float) -> tuple[float, float]:
    """Rotate a (right, forward) offset of a vehicle facing ``heading_deg`` into (north, east)."""
    h = math.radians(heading_deg)
    north = forward_m * math.cos(h) - right_m * math.sin(h)
    east = forward_m * math.sin(h) + right_m * math.cos(h)
    return north, east


def distance_3d_m(a: GlobalPosition, b: GlobalPosition) -> float:
    """Straight-line distance combining the horizontal great-circle distance and the altitude gap."""
    horizontal = haversine_m(a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg)
    return math.hypot(horizontal, a.alt_amsl_m - b.alt_amsl_m)


def ned_between(origin: GlobalPosition, position: GlobalPosition) -> tuple[float, float, float]:
    """(north, east, down) of ``position`` from ``origin``: the inverse of :func:`offset_ned`,
    in the local flat-Earth approximation that is exact to centimetres within a few kilometres."""
    north = math.radians(position.lat_deg - origin.lat_deg) * EARTH_RADIUS_M
    dlon = (position.lon_deg - origin.lon_deg + 540.0) % 360.0 - 180.0
    east = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(origin.lat_deg))
    return north, east, origin.alt_amsl_m - position.alt_amsl_m
