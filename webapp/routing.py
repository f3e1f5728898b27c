"""Websocket routes of the project: the live fleet stream (fleet.live) and the missions' live
events (missions.consumers)."""

from __future__ import annotations

from django.urls import URLPattern, URLResolver, path

from fleet.live.consumers import FleetConsumer
from missions.consumers import MissionsConsumer

websocket_urlpatterns: list[URLPattern | URLResolver] = [
    # Channels routes ASGI applications with Django's path(); django-stubs knows only views.
    path("ws/fleet", FleetConsumer.as_asgi(), name="ws-fleet"),  # type: ignore[arg-type]
    path("ws/missions", MissionsConsumer.as_asgi(), name="ws-missions"),  # type: ignore[arg-type]
]
