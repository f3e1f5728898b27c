"""Handing missions to the broker: at launch, when a scheduled one is due, and again when a message
was lost. Each hand-over sets ``enqueued_at``; a mission runs at most once however often it is
handed over, because the task claims it first (:func:`missions.runner.claim`)."""

from __future__ import annotations

import logging
from datetime import datetime, timedelta

from django.conf import settings
from django.db import transaction
from django.db.models import Q
from django.utils import timezone

from missions.engine.causes import MissionStatus
from missions.keys import MISSIONS_QUEUE
from missions.models import Mission

log = logging.getLogger("missions.dispatch")


def enqueue_on_commit(mission_id: str) -> None:
    """Send the mission's task once the transaction that made the mission due commits."""
    transaction.on_commit(lambda: _send(mission_id))


def _send(mission_id: str) -> None:
    from missions.tasks import run_mission_task

    run_mission_task.apply_async((mission_id,), queue=MISSIONS_QUEUE)


def due(now: datetime | None = None) -> list[str]:
    """Hand over every pending mission whose start time has come and that was never handed over
    (scheduled) or was handed over ``FLEETDECK_MISSION_REQUEUE_S`` ago and is still unclaimed."""
    now = now or timezone.now()
    stale = now - timedelta(seconds=settings.FLEETDECK_MISSION_REQUEUE_S)
    candidates = Mission.objects.filter(
        Q(start_at__isnull=True) | Q(start_at__lte=now),
        Q(enqueued_at__isnull=True) | Q(enqueued_at__lt=stale),
        status=MissionStatus.PENDING.value,
    ).values_list("id", "enqueued_at")
    sent = []
    for mission_id, enqueued_at in candidates:
        with transaction.atomic():
            # Conditional on what was read: two schedulers never both hand the same mission over.
            if Mission.objects.filter(
                pk=mission_id, status=MissionStatus.PENDING.value, enqueued_at=enqueued_at
            ).update(enqueued_at=now):
                enqueue_on_commit(mission_id)
                sent.append(mission_id)
        if enqueued_at is not None:
            log.warning(
                "mission %s was handed to a worker at %s and never claimed: handing it again",
                mission_id,
                enqueued_at,
            )
    return sent
