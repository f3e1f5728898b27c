"""The pages' strict setting parsers: a bad value is refused naming the variable."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet.domain.env import SettingsError
from tests.support.settings import run_with_settings
from webapp.pages.settings import OSM_TILE_URL, Position, env_directory, env_position, env_tile_url

NAME = "FLEETDECK_GROUND_POSITION"


def test_a_ground_position_is_lat_lon_and_optionally_alt() -> None:
    assert env_position(NAME, {NAME: " 40.63349, -8.66081 "}) == Position(40.63349, -8.66081, None)
    assert env_position(NAME, {NAME: "40.63349,-8.66081,8.2"}) == Position(40.63349, -8.66081, 8.2)
    assert env_position(NAME, {}) is None


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("40.6", "a position 'lat,lon'"),
        ("40.6,-8.6,1,2", "a position 'lat,lon'"),
        ("north,-8.6", "a position 'lat,lon'"),
        ("nan,-8.6", "a position 'lat,lon'"),
        ("91,-8.6", "latitude must be within ±90"),
        ("40.6,-181", "longitude must be within ±180"),
        ("40.6,-8.6,20000", "altitude must be within"),
    ],
)
def test_a_bad_ground_position_is_refused_by_name(value: str, why: str) -> None:
    with pytest.raises(SettingsError, match=why) as raised:
        env_position(NAME, {NAME: value})
    assert str(raised.value).startswith(f"environment variable {NAME}={value!r}")


def test_a_tile_url_needs_its_placeholders_and_none_means_no_tiles() -> None:
    name = "FLEETDECK_TILE_URL"
    assert env_tile_url(name, OSM_TILE_URL, {}) == OSM_TILE_URL
    assert env_tile_url(name, OSM_TILE_URL, {name: "none"}) is None
    assert env_tile_url(name, OSM_TILE_URL, {name: "/tiles/{z}/{x}/{y}.jpg"}) == "/tiles/{z}/{x}/{y}.jpg"
    for bad in ("https://tiles.example/{z}/{x}.png", "ftp://t/{z}/{x}/{y}.png", "tiles/{z}/{x}/{y}"):
        with pytest.raises(SettingsError, match="a tile URL template"):
            env_tile_url(name, OSM_TILE_URL, {name: bad})


def test_a_tile_folder_must_exist(tmp_path: Path) -> None:
    name = "FLEETDECK_TILES_DIR"
    assert env_directory(name, {name: str(tmp_path)}) == tmp_path.resolve()
    with pytest.raises(SettingsError, match="an existing directory"):
        env_directory(name, {name: str(tmp_path / "missing")})


_SERVE = """
import asyncio, django
django.setup()
from django.test import AsyncClient

async def main():
    r = await AsyncClient().get("/static/assets/main-AAAAaaaa.js")
    body = b"".join([chunk async for chunk in r.streaming_content])
    print(r.status_code, r.headers.get("Cache-Control").replace(" ", ""), body.decode())

asyncio.run(main())
"""


def test_the_build_is_served_by_the_asgi_app_and_hashed_files_are_cached_for_ever(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "assets" / "main-AAAAaaaa.js").write_text("console.log('built')")
    env = {"FLEETDECK_FRONTEND_DIST": str(dist), "DEBUG": "false", "SECRET_KEY": "test-only-secret"}
    result = run_with_settings(_SERVE, tmp_path, env, inherit=lambda name: name not in env, timeout_s=120)
    assert result.returncode == 0, result.stderr
    status, cache, body = result.stdout.strip().split(" ", 2)
    assert (status, body) == ("200", "console.log('built')")
    assert "immutable" in cache


@pytest.mark.parametrize(
    ("variable", "value"),
    [
        ("FLEETDECK_GROUND_POSITION", "40.6"),
        ("FLEETDECK_TILE_URL", "tiles"),
        ("FLEETDECK_TILES_DIR", "/nowhere"),
    ],
)
def test_a_bad_page_setting_stops_django_naming_it(tmp_path: Path, variable: str, value: str) -> None:
    result = run_with_settings(
        "import django; django.setup()", tmp_path, {variable: value}, inherit=lambda name: name != variable
    )
    assert result.returncode != 0
    assert "ImproperlyConfigured" in result.stderr
    assert f"environment variable {variable}={value!r}" in result.stderr
