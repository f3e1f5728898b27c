"""Project-level views that belong to no app."""

from __future__ import annotations

from django.http import HttpRequest, JsonResponse
from django.views.decorators.http import require_GET


@require_GET
def healthz(request: HttpRequest) -> JsonResponse:
    """Liveness probe for process runners and load balancers: the web process answers."""
    return JsonResponse({"status": "ok"})
