"""Reading the missions' records: the history's filters, a mission's latest trace steps and its
drones' tracks from the telemetry history."""

from __future__ import annotations

from typing import Any

from django.db.models import QuerySet

from fleet.models import TelemetrySample
from missions.models import Mission, MissionTraceStep

#: Trace steps a mission's page gets at most (the latest ones).
TRACE_LIMIT = 5_000
#: Points per drone track at most (evenly thinned beyond it, the last point always kept).
TRACK_POINTS = 2_000


def search(statuses: list[str], author: str | None, drone: str | None) -> QuerySet[Mission]:
    """Matching missions, newest first."""
    missions = Mission.objects.all()
    if statuses:
        missions = missions.filter(status__in=statuses)
    if author is not None:
        missions = missions.filter(author_name=author)
    if drone is not None:
        missions = missions.filter(drones__drone_id=drone)
    return missions.order_by("-created_at", "-id")


def latest_trace(mission: Mission, limit: int = TRACE_LIMIT) -> tuple[list[MissionTraceStep], int]:
    """The latest ``limit`` steps, oldest first, and how many there are in all."""
    steps = MissionTraceStep.objects.filter(mission=mission)
    latest = list(steps.order_by("-id")[:limit])
    latest.reverse()
    return latest, steps.count() if len(latest) == limit else len(latest)


def tracks(mission: Mission, max_points: int = TRACK_POINTS) -> dict[str, list[list[float]]]:
    """Per drone, ``[ms, lat, lon, alt]`` of each telemetry sample stamped with the mission."""
    samples = (
        TelemetrySample.objects.filter(mission_id=mission.id)
        .order_by("drone_id", "timestamp", "id")
        .values_list("drone_id", "timestamp", "data")
    )
    result: dict[str, list[list[float]]] = {}
    for drone_id, timestamp, data in samples.iterator(chunk_size=2000):
        point = _point(timestamp.timestamp() * 1000, data)
        if point is not None:
            result.setdefault(drone_id, []).append(point)
    return {drone_id: _thin(points, max_points) for drone_id, points in result.items()}


def _point(at_ms: float, data: Any) -> list[float] | None:
    position = data.get("position") if isinstance(data, dict) else None
    if not isinstance(position, dict) or position.get("lat") is None or position.get("lon") is None:
        return None
    return [int(at_ms), position["lat"], position["lon"], position.get("alt")]


def _thin(points: list[list[float]], max_points: int) -> list[list[float]]:
    if len(points) <= max_points:
        return points
    step = len(points) / (max_points - 1)
    return [points[int(i * step)] for i in range(max_points - 1)] + [points[-1]]
