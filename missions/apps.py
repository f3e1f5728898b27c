"""Django app of the missions: their records, the Celery task that runs them, the API and the live
stream. The framework-free parts (``missions/dsl``, ``missions/sandbox``, ``missions/engine``)
import nothing of it."""

from __future__ import annotations

from django.apps import AppConfig


class MissionsConfig(AppConfig):
    name = "missions"
    label = "missions"
    verbose_name = "Missions"
    default_auto_field = "django.db.models.BigAutoField"
