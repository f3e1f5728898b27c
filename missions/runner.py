"""One mission's run in a worker: claim it, run the engine with its recorder and control, end.

The claim is one conditional UPDATE (``pending`` → ``running``, naming this worker): a second
delivery of the same task, or a mission cancelled before a worker took it, finds nothing to claim
and does nothing. The heartbeat is set right after the claim and refreshed every second until
the task returns (:class:`missions.heartbeat.Beating`); the reaper allows a claim
``FLEETDECK_MISSION_HEARTBEAT_TTL_S`` before it looks for one. For the mission's life two threads
feed its control: the API's requests (:class:`missions.control.ControlPump`) and the fleet bridge's
requests to end it (:func:`missions.engine.fleet_end.follow_end_requests`).
"""

from __future__ import annotations

import logging
import os
import threading

from django.conf import settings
from django.db import close_old_connections
from django.utils import timezone

from agent.protocol import now_ms
from fleet.api.deps import get_fleet_client
from fleet.client import FleetClient
from fleet.domain.env import SettingsError
from missions import heartbeat
from missions.control import ControlPump
from missions.engine.api import (
    Cause,
    Limits,
    MissionControl,
    MissionSpec,
    MissionStatus,
    Outcome,
    run_mission,
)
from missions.engine.fleet_end import follow_end_requests
from missions.models import Mission
from missions.recorder import MissionRecorder, final_update
from missions.writer import record_writer

log = logging.getLogger("missions.runner")

#: The controls of the missions this process runs now, by mission id.
_running: dict[str, MissionControl] = {}
_running_lock = threading.Lock()
#: The detail of the missions a stopping worker cancels.
WORKER_STOPPING = "its worker was stopped"


def cancel_all(reason: str = WORKER_STOPPING) -> list[str]:
    """Cancel every mission this process runs (its worker is being stopped: each ends properly,
    its drones get ``on_end``, rather than waiting for the reaper); the ids."""
    with _running_lock:
        running = dict(_running)
    for control in running.values():
        control.cancel(reason)
    return list(running)


def claim(mission_id: str) -> Mission | None:
    """Take the mission for this worker, if it is still pending and due; else ``None``."""
    now = timezone.now()
    claimed = (
        Mission.objects.filter(pk=mission_id, status=MissionStatus.PENDING.value)
        .exclude(start_at__gt=now)
        .update(status=MissionStatus.RUNNING.value, worker=heartbeat.worker_name(), started_at=now)
    )
    if not claimed:
        return None
    heartbeat.beat(get_fleet_client().redis, mission_id)
    return Mission.objects.get(pk=mission_id)


def execute(mission_id: str) -> Outcome | None:
    """Run the mission if this worker claims it; its outcome, or ``None`` when there was nothing
    to run (already claimed, cancelled, unknown)."""
    mission = claim(mission_id)
    if mission is None:
        log.info(
            "mission %s: not pending (claimed elsewhere, cancelled or unknown): nothing to run", mission_id
        )
        return None
    # A fleet client of its own: its blocking reads (control, end requests, command replies) take
    # connections from its own pool, never from one the process's other missions wait on.
    fleet = FleetClient(settings.REDIS_URL)
    try:
        with heartbeat.Beating(fleet.redis, mission_id):
            return _run(mission, fleet)
    finally:
        fleet.redis.close()


def _run(mission: Mission, fleet: FleetClient) -> Outcome:
    mission_id = mission.id
    writer = record_writer()
    recorder = MissionRecorder(mission_id, writer)
    try:
        spec = MissionSpec(
            mission_id=mission.id,
            name=mission.name,
            source=mission.source,
            on_end=mission.on_end,  # type: ignore[arg-type]  # checked at upload and by the spec
            author=mission.author_name,
            limits=Limits.from_environ(os.environ),
        )
    except (SettingsError, ValueError) as exc:
        log.error("mission %s cannot start: %s", mission_id, exc)
        outcome = Outcome(MissionStatus.FAILED, Cause.UNEXPECTED, f"the worker cannot run it: {exc}")
        writer.update(final_update(mission_id, outcome, now_ms()))
        writer.flush()
        return outcome
    close_old_connections()  # the run writes through the writer's connection, not this thread's
    control = MissionControl()
    pump = ControlPump(fleet.redis, mission_id, control)
    pump.start()
    with _running_lock:
        _running[mission_id] = control
    stop_following = threading.Event()
    follower = _follow_end_requests(fleet, mission_id, control, stop_following)
    try:
        outcome = run_mission(spec, fleet, recorder, control)
    finally:
        with _running_lock:
            _running.pop(mission_id, None)
        stop_following.set()
        pump.stop()
        follower.join(2)
        if not writer.flush():
            log.error("mission %s: its records were not all written within the flush timeout", mission_id)
    log.info("mission %s ended %s (%s)", mission_id, outcome.status, outcome.cause)
    return outcome


def _follow_end_requests(
    fleet: FleetClient, mission_id: str, control: MissionControl, stop: threading.Event
) -> threading.Thread:
    """The fleet bridge's requests to end the mission, followed on a thread of its own."""
    thread = threading.Thread(
        target=follow_end_requests,
        args=(fleet, mission_id, control, stop),
        name=f"mission-{mission_id}-fleet-end",
        daemon=True,
    )
    thread.start()
    return thread
