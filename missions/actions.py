"""What the API does to missions: launch, cancel, pause, resume. Each checks the mission's state
(raising a :mod:`missions.errors` error that names it), changes the record, and emits the live
event and the Celery task only once the transaction commits."""

from __future__ import annotations

import time
from typing import Any

from django.conf import settings
from django.db import transaction
from django.utils import timezone

from agent.protocol import now_ms
from fleet.api.deps import get_fleet_client
from missions import live
from missions.control import Request, send_request
from missions.dispatch import enqueue_on_commit
from missions.engine.api import Cause, MissionStatus
from missions.errors import MissionEnded, MissionNotFound, MissionNotRunning
from missions.launch import Launch
from missions.models import Mission, MissionEvent

#: How often a cancel looks whether the mission has ended.
CANCEL_POLL_S = 0.05


def get_mission(mission_id: str) -> Mission:
    try:
        return Mission.objects.get(pk=mission_id)
    except Mission.DoesNotExist:
        raise MissionNotFound(f"no mission {mission_id!r}", missionId=mission_id) from None


def _event(mission_id: str, kind: str, data: dict[str, Any]) -> None:
    """Record the event with the transaction, publish it after the commit."""
    MissionEvent.objects.create(mission_id=mission_id, at_ms=data["atMs"], kind=kind, data=data)
    payload = live.event(mission_id, kind, **data)
    transaction.on_commit(lambda: live.publish(get_fleet_client().redis, [payload]))


def launch(request: Launch, user: Any) -> Mission:
    """Store the mission, and hand it to the broker unless it starts later (then beat does)."""
    with transaction.atomic():
        due = request.start_at is None or request.start_at <= timezone.now()
        mission = Mission.objects.create(
            name=request.name,
            source=request.source,
            on_end=request.on_end,
            start_at=request.start_at,
            author=user if user.is_authenticated else None,
            author_name=user.get_username(),
            enqueued_at=timezone.now() if due else None,
        )
        _event(
            mission.id,
            "status",
            {"atMs": now_ms(), "status": "pending", "cause": None, "detail": None, "line": None},
        )
        if due:
            enqueue_on_commit(mission.id)
    return mission


def cancel(mission_id: str, user: Any) -> Mission:
    """End the mission for the user. A pending one is cancelled at once; a running one is asked
    to end (its engine stops the code, gives its drones ``on_end`` and records ``cancelled``), and
    this waits up to ``FLEETDECK_MISSION_CANCEL_WAIT_S`` for that; an ended one is a conflict."""
    by = user.get_username()
    at_ms = now_ms()
    with transaction.atomic():
        mission = get_mission(mission_id)
        if Mission.objects.filter(pk=mission_id, status=MissionStatus.PENDING.value).update(
            status=MissionStatus.CANCELLED.value,
            cause=Cause.USER.value,
            detail=f"cancelled by {by} before it started",
            ended_at=timezone.now(),
        ):
            _event(mission_id, "cancel", {"atMs": at_ms, "by": by})
            _event(
                mission_id,
                "status",
                {"atMs": at_ms, "status": "cancelled", "cause": "user", "detail": None, "line": None},
            )
            return get_mission(mission_id)
        mission = get_mission(mission_id)
        _check_running(mission, "cancel")
        _event(mission_id, "cancel", {"atMs": at_ms, "by": by})
        transaction.on_commit(lambda: send_request(get_fleet_client().redis, mission_id, "cancel"))
    return _wait_ended(mission_id, settings.FLEETDECK_MISSION_CANCEL_WAIT_S)


def pause(mission_id: str, user: Any) -> Mission:
    """Hold the running mission's drones; its next command waits for :func:`resume`."""
    return _switch(mission_id, user, "pause", paused=True)


def resume(mission_id: str, user: Any) -> Mission:
    return _switch(mission_id, user, "resume", paused=False)


def _switch(mission_id: str, user: Any, kind: Request, *, paused: bool) -> Mission:
    with transaction.atomic():
        mission = get_mission(mission_id)
        _check_running(mission, kind)
        if mission.paused == paused:
            return mission  # already so: nothing to ask
        Mission.objects.filter(pk=mission_id).update(paused=paused)
        _event(mission_id, kind, {"atMs": now_ms(), "by": user.get_username()})
        transaction.on_commit(lambda: send_request(get_fleet_client().redis, mission_id, kind))
    return get_mission(mission_id)


def _check_running(mission: Mission, what: str) -> None:
    if mission.final:
        raise MissionEnded(
            f"cannot {what} mission {mission.id}: it has ended ({mission.status}, {mission.cause})",
            status=mission.status,
        )
    if mission.status != MissionStatus.RUNNING.value:
        raise MissionNotRunning(
            f"cannot {what} mission {mission.id}: it is {mission.status}, not running yet",
            status=mission.status,
        )


def _wait_ended(mission_id: str, timeout_s: float) -> Mission:
    deadline = time.monotonic() + timeout_s
    while True:
        mission = get_mission(mission_id)
        if mission.final or time.monotonic() >= deadline:
            return mission
        time.sleep(CANCEL_POLL_S)
