"""Redis names of the missions (beside the fleet's, ``fleet/bridge/keys.py``, under the same prefix)."""

from __future__ import annotations

from fleet.bridge.keys import PREFIX

#: pub/sub: every live mission event, a JSON list of them per message (:mod:`missions.live`).
LIVE = f"{PREFIX}missions:live"


def control(mission_id: str) -> str:
    """List of requests to the running mission (cancel, pause, resume), read by its worker."""
    return f"{PREFIX}missions:{mission_id}:control"


def alive(mission_id: str) -> str:
    """The running mission's heartbeat: its worker refreshes it; gone, the reaper ends the mission."""
    return f"{PREFIX}missions:{mission_id}:alive"


#: The Celery queue of the mission task (a list in the broker's Redis); the periodic tasks have
#: their own (``webapp/celery.py``), so that a worker can be given either.
MISSIONS_QUEUE = "missions"
