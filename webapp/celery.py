"""The Celery application that runs missions, configured from the Django settings (``CELERY_*``)
so that the broker is the same Redis as the rest of the ground station.

Two queues: ``missions`` (one task per mission, for as long as it runs) and ``housekeeping`` (the
periodic tasks of beat: the mission reaper and scheduler, the telemetry purge), so that a worker
can be given either; ``./fleetdeck run``'s worker takes both and runs beat (docs/missions.md).
Periodic tasks expire when they wait longer than their period: a backlog left while no worker ran
is not run a hundred times over.
"""

from __future__ import annotations

import logging
import os

from celery import Celery
from celery.signals import after_setup_logger

from missions.keys import MISSIONS_QUEUE

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")

HOUSEKEEPING_QUEUE = "housekeeping"

app = Celery("fleetdeck")
app.config_from_object("django.conf:settings", namespace="CELERY")
app.conf.task_routes = {"missions.run": {"queue": MISSIONS_QUEUE}}
app.autodiscover_tasks(["fleet", "missions"])

import missions.worker  # noqa: E402, F401 -- connects the worker's start-up signals


def _every(seconds: float, task: str) -> dict[str, object]:
    return {"task": task, "schedule": seconds, "options": {"queue": HOUSEKEEPING_QUEUE, "expires": seconds}}


@after_setup_logger.connect
def _quiet_periodic_tasks(**_: object) -> None:
    """Beat sends a task every second and the worker would log each twice: that goes below
    INFO, so the log keeps what happens to missions (``missions.*``) and every warning."""
    for name in ("celery.beat", "celery.app.trace", "celery.worker.strategy"):
        logging.getLogger(name).setLevel(logging.WARNING)


@app.on_after_finalize.connect
def _schedule(sender: Celery, **_: object) -> None:
    """The beat schedule, from the settings (read once Django's are loaded)."""
    from django.conf import settings

    from fleet.retention import DEFAULT_PURGE_PERIOD_S
    from webapp.env import env_int

    purge_s = env_int("FLEETDECK_TELEMETRY_PURGE_PERIOD_S", DEFAULT_PURGE_PERIOD_S, minimum=1)
    sender.conf.beat_schedule = {
        "missions-reap": _every(settings.FLEETDECK_MISSION_REAP_PERIOD_S, "missions.reap"),
        "missions-dispatch": _every(settings.FLEETDECK_MISSION_DISPATCH_PERIOD_S, "missions.dispatch"),
        "fleet-purge-telemetry": _every(purge_s, "fleet.purge_telemetry"),
    }
