"""Top-level URLs: health check, admin, the drones API (browsable, with DRF's login page until the
fleet pages arrive) and the OpenAPI schema with its docs page."""

from __future__ import annotations

from django.contrib import admin
from django.urls import include, path
from django.views.generic import RedirectView
from drf_spectacular.views import SpectacularAPIView, SpectacularSwaggerView

from webapp.views import healthz

urlpatterns = [
    path("", RedirectView.as_view(url="/api/drones", permanent=False), name="home"),
    path("healthz", healthz, name="healthz"),
    path("api-auth/", include("rest_framework.urls")),
    path("admin/", admin.site.urls),
    path("api/", include("fleet.api.urls")),
    path("api/schema", SpectacularAPIView.as_view(), name="api-schema"),
    path("api/docs", SpectacularSwaggerView.as_view(url_name="api-schema"), name="api-docs"),
]
