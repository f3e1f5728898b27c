"""The fleet's requests to end a running mission, from the mission's end stream into its control.

The bridge appends every request to end a mission (a drone in error, in manual mode, returning on
its own, silent, a failed command, a lost link, a lost sensor) to the mission's stream
(``fleet.bridge.keys.mission_end``). :func:`follow_end_requests` reads that stream from its start,
so a request written before the mission's worker started following, or while Redis could not be
reached, still ends the mission. The application runs it on a thread beside ``run_mission``:

    stop = threading.Event()
    follower = threading.Thread(target=follow_end_requests, args=(fleet, spec.mission_id, control, stop))
    follower.start()
    try:
        outcome = run_mission(spec, fleet, recorder, control)
    finally:
        stop.set()
        follower.join()

Framework-free: it needs only the fleet client and the control.
"""

from __future__ import annotations

import logging
import threading
import time

import redis

from fleet.client import FleetClient
from missions.engine.api import MissionControl

log = logging.getLogger("missions.engine.fleet_end")

#: How long one read waits for a request: the longest a set ``stop`` goes unnoticed.
READ_WAIT_S = 0.5
#: Pause between two attempts while the stream cannot be read.
RETRY_S = 1.0
#: While reads keep failing, one log line per this many seconds.
FAILURE_LOG_EVERY_S = 30.0


def follow_end_requests(
    fleet: FleetClient, mission_id: str, control: MissionControl, stop: threading.Event
) -> None:
    """Hand every request to end ``mission_id`` to ``control.end_requested``, oldest first, from
    the start of the mission's stream until ``stop`` is set. A failing read (Redis unreachable)
    is retried, never raised: the mission must not lose its link to the fleet over a hiccup."""
    after = "0"
    failing_since: float | None = None
    last_logged = 0.0
    while not stop.is_set():
        try:
            requests, after = fleet.read_end_requests(mission_id, after, timeout_s=READ_WAIT_S)
        except Exception as exc:  # Redis down, or anything else: retried; this thread must not end
            now = time.monotonic()
            if failing_since is None or now - last_logged >= FAILURE_LOG_EVERY_S:
                failing_since = failing_since if failing_since is not None else now
                last_logged = now
                log.warning(
                    "mission %s: cannot read the fleet's end requests (%s: %s); retrying every %.0f s",
                    mission_id,
                    type(exc).__name__,
                    exc,
                    RETRY_S,
                    exc_info=not isinstance(exc, redis.RedisError),  # a bug's traceback
                )
            stop.wait(RETRY_S)
            continue
        if failing_since is not None:
            log.warning(
                "mission %s: reading the fleet's end requests again after %.0f s",
                mission_id,
                time.monotonic() - failing_since,
            )
            failing_since = None
        for request in requests:
            control.end_requested(request.drone_id, request.cause, request.detail, request.sensor_type)
