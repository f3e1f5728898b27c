"""Websocket routes of the project; the fleet app adds its live-telemetry consumer here (issue 3)."""

from __future__ import annotations

from django.urls import URLPattern, URLResolver

websocket_urlpatterns: list[URLPattern | URLResolver] = []
