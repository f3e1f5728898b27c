"""Websocket routes of the project: the live fleet stream (fleet.live) and the missions' live
events (missions.consumers)."""

from __future__ import annotations

from django.urls import URLPattern, URLResolver, path

from fleet.live.consumers import FleetConsumer
from missions.consumers import MissionsConsumer

websocket_urlpatterns: list[URLPattern | URLResolver] = [
    path("ws/fleet", FleetConsumer.as_asgi(), name="ws-fleet"),
    path("ws/missions", MissionsConsumer.as_asgi(), name="ws-missions"),
]
