"""``GET /api/drones/logs``: event-log rows (fleet.models.EventLog) as text lines
(docs/reference.md, the event log).

Only the levels info, warn and error are served; a ground event without a drone is shown
under the name ``ground``. Times are shown in ``settings.TIME_ZONE``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from datetime import UTC, datetime, timedelta

from django.utils import timezone

from fleet.domain.descriptions import LogLevel, format_log_line
from fleet.models import EventLog

GROUND_NAME = "ground"
_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
_MS = timedelta(milliseconds=1)
_CHUNK = 2000


def log_lines(
    drone_ids: Iterable[str] = (), levels: Iterable[str] = (), limit: int | None = None
) -> Iterator[str]:
    """The matching lines, oldest first, each ending with a newline; ``limit`` keeps the last N."""
    wanted = [LogLevel(level) for level in levels] or list(LogLevel)
    rows = EventLog.objects.filter(level__in=[level.name for level in wanted])
    drone_ids = list(drone_ids)
    if drone_ids:
        rows = rows.filter(drone_id__in=drone_ids)
    rows = rows.only("timestamp", "drone_id", "level", "text")
    if limit is None:
        ordered: Iterable[EventLog] = rows.order_by("timestamp", "id").iterator(chunk_size=_CHUNK)
    else:
        ordered = reversed(list(rows.order_by("-timestamp", "-id")[:limit]))
    tz = timezone.get_current_timezone()
    for row in ordered:
        at_ms = (row.timestamp - _EPOCH) // _MS
        yield format_log_line(at_ms, LogLevel[row.level], row.drone_id or GROUND_NAME, row.text, tz) + "\n"
