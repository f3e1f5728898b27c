"""How the API reaches a running mission, wherever its worker runs: a Redis list per mission
(``missions.keys.control``) that the API pushes requests onto and the worker's :class:`ControlPump`
pops and turns into :class:`~missions.engine.api.MissionControl` calls. A blocking pop wakes the
pump at once, and the engine takes the request within its 0.1 s tick: a cancel reaches the mission
well inside a second. Requests wait in the list (a day at most) until a worker reads them, so a
request sent while the mission is being claimed is not lost.
"""

from __future__ import annotations

import json
import logging
import threading
from typing import Literal

import redis

from fleet.redis_values import text
from missions import keys
from missions.engine.api import MissionControl

log = logging.getLogger("missions.control")

Request = Literal["cancel", "pause", "resume"]
#: How long an unread request waits for its mission's worker.
REQUEST_TTL_S = 24 * 3600
#: Longest blocking pop: how soon the pump notices it is told to stop.
POP_TIMEOUT_S = 0.25


def send_request(client: redis.Redis, mission_id: str, kind: Request, reason: str | None = None) -> None:
    """Queue ``kind`` for the mission's worker (``reason``: the cancel's cause or free text)."""
    key = keys.control(mission_id)
    body = json.dumps({"kind": kind, "reason": reason})
    with client.pipeline() as pipe:
        pipe.rpush(key, body)
        pipe.expire(key, REQUEST_TTL_S)
        pipe.execute()


def apply_request(control: MissionControl, body: str) -> None:
    """One request as the pump read it, applied to the mission's control."""
    try:
        request = json.loads(body)
        kind = request["kind"]
    except (ValueError, KeyError, TypeError):
        log.error("ignoring a malformed mission control request: %r", body[:200])
        return
    if kind == "cancel":
        control.cancel(request.get("reason") or "user")
    elif kind == "pause":
        control.pause()
    elif kind == "resume":
        control.resume()
    else:
        log.error("ignoring an unknown mission control request: %r", kind)


class ControlPump:
    """The thread that hands a mission's requests to its control, for the mission's life."""

    def __init__(self, client: redis.Redis, mission_id: str, control: MissionControl):
        self._redis = client
        self._key = keys.control(mission_id)
        self._control = control
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, name=f"mission-{mission_id}-control", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _pump(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._redis.blpop([self._key], timeout=POP_TIMEOUT_S)
            except redis.RedisError as exc:
                log.warning("mission control %s: Redis failed (%s), retrying", self._key, exc)
                self._stop.wait(1.0)
                continue
            if item is not None:
                apply_request(self._control, text(item[1]))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(POP_TIMEOUT_S + 1)
        self._redis.delete(self._key)
