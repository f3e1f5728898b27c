"""Ending missions whose worker is gone: nothing stays ``running`` forever.

A running mission's worker refreshes its heartbeat every second (:mod:`missions.heartbeat`). Beat
runs :func:`reap` every ``FLEETDECK_MISSION_REAP_PERIOD_S``, and every worker once when it starts
(after a reboot of everything the heartbeats are gone and every mission left ``running`` is ended).
A mission whose heartbeat has expired ends ``failed`` / ``unexpected``; then its drones — those the
fleet still lists as working for it — get its ``on_end`` action and are released, as the engine
would have done. The same pass frees every drone still working for a mission that ended a while
ago, so a release that failed while the bridge was away is done later. The worker, should it be
alive after all (starved of CPU past the TTL), is told to cancel too, and the record it would write
later is refused (a final status is written only over ``running``).
"""

from __future__ import annotations

import logging
from datetime import timedelta

from django.conf import settings
from django.db import transaction
from django.db.models import Q
from django.utils import timezone

from agent.protocol import now_ms
from fleet.client import FleetClient
from missions import heartbeat, live
from missions.control import send_request
from missions.engine.api import Cause, MissionStatus
from missions.engine.errors import FLEET_ERRORS
from missions.engine.on_end import apply_on_end
from missions.models import Mission, MissionEvent, MissionLogLine

log = logging.getLogger("missions.reaper")


#: How long after a mission ended a drone still working for it counts as left behind (its engine
#: releases its drones before it records the end, so this is only a margin).
ORPHAN_GRACE_S = 10.0


def reap(fleet: FleetClient) -> list[str]:
    """End every running mission whose heartbeat is gone; the ids of those ended. Then free the
    drones still working for a mission that has ended (a release that failed, the bridge away)."""
    ttl = settings.FLEETDECK_MISSION_HEARTBEAT_TTL_S
    claimed_before = timezone.now() - timedelta(seconds=ttl)
    running = list(
        Mission.objects.filter(status=MissionStatus.RUNNING.value, started_at__lt=claimed_before).values_list(
            "id", "on_end", "worker"
        )
    )
    ended = []
    if running:
        beating = heartbeat.alive(fleet.redis, [mission_id for mission_id, _, _ in running])
        ended = [m for m, _, worker in running if not beating[m] and _end(fleet, m, worker, ttl)]
    _release_left_behind(fleet, ended)
    return ended


def _end(fleet: FleetClient, mission_id: str, worker: str, ttl: float) -> bool:
    detail = f"its worker ({worker}) stopped: no heartbeat for {ttl:g} s"
    at_ms = now_ms()
    with transaction.atomic():
        if not Mission.objects.filter(pk=mission_id, status=MissionStatus.RUNNING.value).update(
            status=MissionStatus.FAILED.value,
            cause=Cause.UNEXPECTED.value,
            detail=detail,
            line=None,
            ended_at=timezone.now(),
            paused=False,
            active_drones=[],
        ):
            return False  # it ended meanwhile
        data = {"atMs": at_ms, "status": "failed", "cause": "unexpected", "detail": detail, "line": None}
        MissionEvent.objects.create(mission_id=mission_id, at_ms=at_ms, kind="status", data=data)
        transaction.on_commit(lambda: live.publish(fleet.redis, [live.event(mission_id, "status", **data)]))
    log.error("mission %s failed: %s", mission_id, detail)
    send_request(fleet.redis, mission_id, "cancel", Cause.UNEXPECTED.value)
    return True


def _release_left_behind(fleet: FleetClient, just_ended: list[str]) -> None:
    """Drones the fleet lists as working for a mission ``just_ended`` by the reaper, or for one
    that ended more than :data:`ORPHAN_GRACE_S` ago, get its ``on_end`` and are released."""
    try:
        held: dict[str, list[str]] = {}
        for view in fleet.drones():
            if view.drone.mission_id is not None:
                held.setdefault(view.drone.mission_id, []).append(view.drone.drone_id)
    except FLEET_ERRORS as exc:
        log.warning("could not list the fleet to free drones of ended missions: %s", exc)
        return
    if not held:
        return
    ended = Mission.objects.filter(
        Q(pk__in=just_ended) | Q(ended_at__lt=timezone.now() - timedelta(seconds=ORPHAN_GRACE_S)),
        pk__in=list(held),
        status__in=[s.value for s in MissionStatus if s.final],
    ).values_list("id", "on_end")
    for mission_id, on_end in ended:
        log.warning("mission %s has ended and holds %s: on_end, then release", mission_id, held[mission_id])
        _release_drones(fleet, mission_id, on_end, held[mission_id])


def _release_drones(fleet: FleetClient, mission_id: str, on_end: str, held: list[str]) -> None:
    """``on_end`` for the mission's drones ``held``, then free them; each step is noted in the
    mission's log."""
    notes: list[str] = []
    apply_on_end(on_end, held, fleet, mission_id, notes.append)
    for drone_id in held:
        try:
            fleet.release_mission(drone_id, mission_id)
            notes.append(f"released {drone_id}")
        except FLEET_ERRORS as exc:
            notes.append(f"could not release {drone_id}: {exc}")
    at_ms = now_ms()
    lines = [MissionLogLine(mission_id=mission_id, at_ms=at_ms, subroutine="engine", text=t) for t in notes]
    MissionLogLine.objects.bulk_create(lines)
    live.publish(
        fleet.redis,
        [live.event(mission_id, "log", atMs=at_ms, subroutine="engine", text=line.text) for line in lines],
    )
