"""What every page is told about its user and the map, embedded as JSON (``json_script``) and
read by frontend/src/config.ts: the two sides of one declaration, kept next to each other."""

from __future__ import annotations

from typing import Any

from django.conf import settings
from django.http import HttpRequest
from django.middleware.csrf import get_token
from django.urls import reverse

from accounts.roles import Role, has_role, role_of


def page_config(request: HttpRequest, page: str) -> dict[str, Any]:
    role = role_of(request.user)
    ground = settings.FLEETDECK_GROUND_POSITION
    return {
        "page": page,
        "user": {"name": request.user.get_username(), "role": None if role is None else str(role)},
        "canCommand": has_role(request.user, Role.OPERATOR),
        "csrfToken": get_token(request),
        "urls": {"api": "/api/", "ws": "/ws/fleet", "login": reverse("login")},
        "map": {
            "tileUrl": settings.FLEETDECK_TILE_URL,
            "attribution": settings.FLEETDECK_TILE_ATTRIBUTION,
            "maxZoom": settings.FLEETDECK_TILE_MAX_ZOOM,
            "ground": None if ground is None else ground.to_dict(),
        },
        "trailMinutes": settings.FLEETDECK_TRAIL_MINUTES,
        "timeZone": settings.TIME_ZONE,
    }


def user_role(request: HttpRequest) -> dict[str, Any]:
    """Template context processor: the user's role for the page header ("viewer", ...)."""
    role = role_of(getattr(request, "user", None))
    return {"role": None if role is None else str(role)}
