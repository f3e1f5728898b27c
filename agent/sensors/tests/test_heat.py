from __future__ import annotations

import pytest

from agent.geo import destination
from agent.sensors.heat import HeatSource, source_temperature, temperature_at

FIRE = HeatSource(lat_deg=40.633400, lon_deg=-8.660815, radius_m=50.0, temp_c=60.0)


def test_the_centre_of_a_source_reads_its_temperature() -> None:
    assert temperature_at(FIRE.lat_deg, FIRE.lon_deg, 20.0, [FIRE]) == pytest.approx(60.0)


def test_the_temperature_falls_linearly_to_the_environment_at_the_radius() -> None:
    assert source_temperature(FIRE, 25.0, 20.0) == pytest.approx(40.0)
    assert source_temperature(FIRE, 12.5, 20.0) == pytest.approx(50.0)
    lat, lon = destination(FIRE.lat_deg, FIRE.lon_deg, 90.0, 25.0)
    assert temperature_at(lat, lon, 20.0, [FIRE]) == pytest.approx(40.0, abs=0.01)


def test_outside_every_radius_the_environment_temperature_is_read() -> None:
    assert source_temperature(FIRE, 50.0, 20.0) == 20.0
    lat, lon = destination(FIRE.lat_deg, FIRE.lon_deg, 0.0, 80.0)
    assert temperature_at(lat, lon, 20.0, [FIRE]) == 20.0


def test_without_sources_the_environment_temperature_is_read() -> None:
    assert temperature_at(40.0, -8.0, 17.5, []) == 17.5


def test_where_sources_overlap_the_hottest_wins() -> None:
    lat, lon = destination(FIRE.lat_deg, FIRE.lon_deg, 90.0, 25.0)
    small_hot = HeatSource(lat_deg=lat, lon_deg=lon, radius_m=10.0, temp_c=100.0)
    # At the small source's centre: 100 beats FIRE's 40 there.
    assert temperature_at(lat, lon, 20.0, [FIRE, small_hot]) == pytest.approx(100.0)
    # At FIRE's centre the small source does not reach: FIRE's 60 wins.
    assert temperature_at(FIRE.lat_deg, FIRE.lon_deg, 20.0, [FIRE, small_hot]) == pytest.approx(60.0)
