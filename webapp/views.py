"""Project-level views: the health check, and the browser pages (login, the fleet page, the
local map tiles). Pages are rendered by Django and filled by the front-end (frontend/)."""

from __future__ import annotations

from django.conf import settings
from django.contrib.auth.decorators import login_required
from django.http import Http404, HttpRequest, HttpResponse, HttpResponseBase, JsonResponse
from django.shortcuts import render
from django.views.decorators.cache import cache_control
from django.views.decorators.http import require_GET
from django.views.static import serve

from accounts.roles import role_of
from webapp.pages.context import page_config

#: Extensions of the tiles FLEETDECK_TILES_DIR may hold (XYZ layout: <z>/<x>/<y>.<ext>).
TILE_EXTENSIONS = frozenset({"png", "jpg", "jpeg", "webp"})


@require_GET
def healthz(request: HttpRequest) -> JsonResponse:
    """Liveness probe for process runners and load balancers: the web process answers."""
    return JsonResponse({"status": "ok"})


def _page(request: HttpRequest, page: str, template: str) -> HttpResponse:
    """A page of the front-end; a user without a role is told so instead of a page that could
    only fail (the API and the websocket would refuse it everything)."""
    if role_of(request.user) is None:
        return render(request, "no_role.html", {"page": page}, status=403)
    return render(request, template, {"page": page, "config": page_config(request, page)})


@login_required
@require_GET
def fleet(request: HttpRequest) -> HttpResponse:
    """The fleet map, list, drone panel, command panel and log (frontend/src/pages/fleet)."""
    return _page(request, "fleet", "fleet.html")


@login_required
@require_GET
@cache_control(private=True, max_age=86_400)
def tile(request: HttpRequest, z: int, x: int, y: int, ext: str) -> HttpResponseBase:
    """A map tile from FLEETDECK_TILES_DIR, for the field without internet."""
    root = settings.FLEETDECK_TILES_DIR
    if root is None or ext not in TILE_EXTENSIONS:
        raise Http404("no local tiles are configured (FLEETDECK_TILES_DIR)")
    return serve(request, f"{z}/{x}/{y}.{ext}", document_root=str(root))
