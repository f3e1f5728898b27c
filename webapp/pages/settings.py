"""Strict parsers of the pages' settings (webapp/settings.py, "Browser pages"): the map's tiles
and the ground station's position. A bad value stops the process with a message naming the
variable, like every other setting (fleet.domain.env)."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fleet.domain.env import SettingsError

#: The tiles of the OpenStreetMap project, with the attribution its tile policy requires.
OSM_TILE_URL = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"
OSM_ATTRIBUTION = '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors'
#: The URL of the tiles of FLEETDECK_TILES_DIR, served by webapp.views.tile.
LOCAL_TILE_URL = "/tiles/{z}/{x}/{y}.png"
#: FLEETDECK_TILE_URL=none: no tiles at all, the coordinate grid only.
NO_TILES = "none"
_TEMPLATE_PART = re.compile(r"\{[a-z]\}")
#: A file of the front-end build: Vite names it <name>-<8-character content hash>.<ext>.
_HASHED_BUILD_FILE = re.compile(r"/assets/[^/]+-[0-9A-Za-z_-]{8}\.[0-9a-z]+$")


@dataclass(frozen=True, slots=True)
class Position:
    lat: float
    lon: float
    alt: float | None

    def to_dict(self) -> dict[str, float | None]:
        return {"lat": self.lat, "lon": self.lon, "alt": self.alt}


def _raw(name: str, environ: Mapping[str, str] | None) -> str | None:
    value = (os.environ if environ is None else environ).get(name, "").strip()
    return value or None


def env_position(name: str, environ: Mapping[str, str] | None = None) -> Position | None:
    """``lat,lon`` or ``lat,lon,alt`` in degrees and metres above mean sea level; unset: None."""
    value = _raw(name, environ)
    if value is None:
        return None
    expected = "a position 'lat,lon' or 'lat,lon,alt' (degrees, metres AMSL), e.g. 40.63349,-8.66081,8.2"
    parts = [p.strip() for p in value.split(",")]
    if len(parts) not in (2, 3):
        raise SettingsError(name, value, expected)
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        raise SettingsError(name, value, expected) from None
    if not all(math.isfinite(n) for n in numbers):
        raise SettingsError(name, value, expected)
    lat, lon = numbers[0], numbers[1]
    if not -90 <= lat <= 90:
        raise SettingsError(name, value, f"{expected}; the latitude must be within ±90")
    if not -180 <= lon <= 180:
        raise SettingsError(name, value, f"{expected}; the longitude must be within ±180")
    alt = numbers[2] if len(numbers) == 3 else None
    if alt is not None and not -500 <= alt <= 10_000:
        raise SettingsError(name, value, f"{expected}; the altitude must be within -500..10000 m")
    return Position(lat, lon, alt)


def env_directory(name: str, environ: Mapping[str, str] | None = None) -> Path | None:
    """An existing directory; unset: None."""
    value = _raw(name, environ)
    if value is None:
        return None
    path = Path(value).expanduser()
    if not path.is_dir():
        raise SettingsError(name, value, "an existing directory")
    return path.resolve()


def env_tile_url(name: str, default: str, environ: Mapping[str, str] | None = None) -> str | None:
    """An XYZ tile URL template with ``{z}``, ``{x}`` and ``{y}`` (http(s):// or a path on this
    server), or ``none`` for no tiles (None)."""
    value = _raw(name, environ)
    if value is None:
        return default
    if value.lower() == NO_TILES:
        return None
    parts = set(_TEMPLATE_PART.findall(value))
    if not {"{z}", "{x}", "{y}"} <= parts or not re.match(r"(https?://|/)", value):
        raise SettingsError(
            name,
            value,
            "a tile URL template with {z}, {x} and {y} starting with http://, https:// or /, or 'none'",
        )
    return value


def cache_headers(headers: Any, path: str, url: str) -> None:
    """``SERVESTATIC_ADD_HEADERS_FUNCTION``: the build's hashed files never change under their
    name, so browsers may keep them for good (ServeStatic's own test only knows Django's
    manifest storage)."""
    if _HASHED_BUILD_FILE.search(url):
        headers["Cache-Control"] = "max-age=315360000, public, immutable"
