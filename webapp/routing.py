"""Websocket routes of the project: the live fleet stream (fleet.live, docs/api.md)."""

from __future__ import annotations

from django.urls import URLPattern, URLResolver, path

from fleet.live.consumers import FleetConsumer

websocket_urlpatterns: list[URLPattern | URLResolver] = [
    # Channels routes ASGI applications with Django's path(); django-stubs knows only views.
    path("ws/fleet", FleetConsumer.as_asgi(), name="ws-fleet"),  # type: ignore[arg-type]
]
