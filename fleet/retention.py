"""How long telemetry history is kept, and the one way it is deleted.

The bridge, which writes the history, also keeps it within ``FLEETDECK_TELEMETRY_RETENTION_DAYS``
(fleet/bridge/db_writer.py: a chunk at a time between its inserts), so no deployment depends on a
cron job someone forgot; ``manage.py purge_telemetry`` does the same by hand.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime, timedelta
from typing import Any

from django.utils import timezone

from fleet.domain.env import env_int

DEFAULT_RETENTION_DAYS = 30
#: How often the bridge looks for expired history (and once at its start).
DEFAULT_PURGE_PERIOD_S = 3600
#: Rows per DELETE: short statements, so that inserts (and on SQLite the one writer lock) never
#: wait long behind a purge of months of history.
PURGE_CHUNK = 5_000


def retention_days(environ: Mapping[str, str] | None = None) -> int:
    """``FLEETDECK_TELEMETRY_RETENTION_DAYS`` (at least 1; a bad value raises
    :class:`~fleet.domain.env.SettingsError` naming it)."""
    return env_int("FLEETDECK_TELEMETRY_RETENTION_DAYS", DEFAULT_RETENTION_DAYS, environ, minimum=1)


def cutoff(days: int, now: datetime | None = None) -> datetime:
    """Samples stamped before this are older than ``days``."""
    return (now or timezone.now()) - timedelta(days=days)


def _samples() -> Any:
    """The history's manager, imported when first used: the bridge's settings read
    :func:`retention_days` before Django's apps are loaded."""
    from fleet.models import TelemetrySample

    return TelemetrySample.objects


def expired(days: int) -> int:
    """How many samples are older than ``days``."""
    return _samples().filter(timestamp__lt=cutoff(days)).count()


def purge_chunk(days: int, chunk: int = PURGE_CHUNK) -> int:
    """Delete up to ``chunk`` of the oldest samples older than ``days``; returns how many went
    (fewer than ``chunk``: nothing older is left)."""
    ids = list(
        _samples()
        .filter(timestamp__lt=cutoff(days))
        .order_by("timestamp")
        .values_list("id", flat=True)[:chunk]
    )
    if not ids:
        return 0
    deleted, _ = _samples().filter(id__in=ids).delete()
    return deleted


def purge(days: int, chunk: int = PURGE_CHUNK) -> int:
    """Delete every sample older than ``days``, a chunk at a time; returns how many went."""
    total = 0
    while (deleted := purge_chunk(days, chunk)) == chunk:
        total += deleted
    return total + deleted
