"""The simulated temperature field: heat sources with a linear fall-off.

Pure and I/O-free so it can be tested with numbers. Each source is ``temp`` at its centre and falls
linearly to the environment temperature at ``radius``; outside every radius the reading is the
environment's, and where sources overlap the hottest wins. Not a fire model -- a stand-in that lets
missions react to a sensor.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from agent.geo import haversine_m


@dataclass(frozen=True)
class HeatSource:
    """A round heat source: centre, radius of influence and temperature at the centre."""

    lat_deg: float
    lon_deg: float
    radius_m: float
    temp_c: float


def source_temperature(source: HeatSource, distance_m: float, environment_c: float) -> float:
    """What one source contributes at ``distance_m`` from its centre."""
    if distance_m >= source.radius_m:
        return environment_c
    fraction = distance_m / source.radius_m
    return source.temp_c + (environment_c - source.temp_c) * fraction


def temperature_at(
    lat_deg: float, lon_deg: float, environment_c: float, sources: Iterable[HeatSource]
) -> float:
    """The reading at a position: the maximum over the sources, or the environment when none reach."""
    readings = [
        source_temperature(s, haversine_m(lat_deg, lon_deg, s.lat_deg, s.lon_deg), environment_c)
        for s in sources
    ]
    return max(readings, default=environment_c)
