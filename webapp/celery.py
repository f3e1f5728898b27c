"""The Celery application that runs missions, configured from the Django settings (``CELERY_*``)
so that the broker is the same Redis as the rest of the ground station."""

from __future__ import annotations

import os

from celery import Celery

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")

app = Celery("fleetdeck")
app.config_from_object("django.conf:settings", namespace="CELERY")
app.autodiscover_tasks()
