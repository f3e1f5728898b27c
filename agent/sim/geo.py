"""Flat-earth conversion between a vehicle's local NED metres and WGS84 degrees.

Accurate to centimetres over the few kilometres a simulated flight covers, and cheap.
"""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0


class LocalFrame:
    """Degrees <-> metres around one origin (a vehicle's spawn point)."""

    __slots__ = ("alt0", "lat0", "lon0", "m_per_deg_lat", "m_per_deg_lon")

    def __init__(self, lat0: float, lon0: float, alt0: float):
        self.lat0, self.lon0, self.alt0 = lat0, lon0, alt0
        self.m_per_deg_lat = math.radians(1.0) * EARTH_RADIUS_M
        self.m_per_deg_lon = self.m_per_deg_lat * math.cos(math.radians(lat0))

    def to_global(self, n: float, e: float) -> tuple[float, float]:
        return self.lat0 + n / self.m_per_deg_lat, self.lon0 + e / self.m_per_deg_lon

    def to_local(self, lat: float, lon: float) -> tuple[float, float]:
        return (lat - self.lat0) * self.m_per_deg_lat, (lon - self.lon0) * self.m_per_deg_lon
