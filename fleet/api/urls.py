"""``/api/`` routes of the drones API; the router puts ``drones/logs`` before ``drones/{id}``."""

from __future__ import annotations

from rest_framework.routers import SimpleRouter

from fleet.api.views import DroneViewSet

router = SimpleRouter(trailing_slash=False)
router.register("drones", DroneViewSet, basename="drone")

urlpatterns = router.urls
