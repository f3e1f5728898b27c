"""Websocket routes of the project: the live fleet stream (fleet.live, issue 3)."""

from __future__ import annotations

from django.urls import URLPattern, URLResolver, path

from fleet.live.consumers import FleetConsumer

websocket_urlpatterns: list[URLPattern | URLResolver] = [
    path("ws/fleet", FleetConsumer.as_asgi(), name="ws-fleet"),
]
