"""``/api/missions`` routes."""

from __future__ import annotations

from rest_framework.routers import SimpleRouter

from missions.api.views import MissionViewSet

router = SimpleRouter(trailing_slash=False)
router.register("missions", MissionViewSet, basename="mission")

urlpatterns = router.urls
