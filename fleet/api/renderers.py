"""The plain-text renderer of ``GET /api/drones/logs`` (the log as text, docs/reference.md)."""

from __future__ import annotations

from typing import Any

from rest_framework.renderers import BaseRenderer


class PlainTextRenderer(BaseRenderer):
    """Renders a string as is; an error body (a dict) as ``code: detail`` so a client reading
    text still learns what was wrong."""

    media_type = "text/plain"
    format = "txt"
    charset = "utf-8"

    def render(
        self, data: Any, accepted_media_type: str | None = None, renderer_context: Any = None
    ) -> bytes:
        if data is None:
            return b""
        if isinstance(data, dict):
            data = f"{data.get('code', 'error')}: {data.get('detail', '')}\n"
        return str(data).encode(self.charset)
