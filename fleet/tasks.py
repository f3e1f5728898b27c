"""The fleet's periodic Celery task: the telemetry history kept within its retention."""

from __future__ import annotations

import logging

from celery import shared_task

from fleet import retention

log = logging.getLogger("fleet.retention")


@shared_task(name="fleet.purge_telemetry", ignore_result=True)
def purge_telemetry_task() -> int:
    days = retention.retention_days()
    purged = retention.purge(days)
    if purged:
        log.info("purged %d telemetry samples older than %d days", purged, days)
    return purged
