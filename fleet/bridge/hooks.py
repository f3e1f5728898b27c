"""An optional hook the bridge calls when the status updater asks a mission to end.

Missions learn of these requests from their end stream (``keys.mission_end``, written by the
ingest thread whatever the hook); ``FLEETDECK_MISSION_END_HOOK`` names a function to call as well
(a notification to an operator's system, a test's probe). Every request is also on ``fd:events``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from django.core.exceptions import ImproperlyConfigured
from django.utils.module_loading import import_string

from fleet.domain.events import MissionEndRequested

log = logging.getLogger("fleet.bridge.hooks")

MissionEndHook = Callable[[MissionEndRequested], None]


def load_hook(path: str) -> MissionEndHook:
    """Import the hook named by a dotted path, failing at start-up rather than at the first call."""
    try:
        hook = import_string(path)
    except ImportError as exc:
        raise ImproperlyConfigured(f"FLEETDECK_MISSION_END_HOOK={path!r} cannot be imported: {exc}") from None
    if not callable(hook):
        raise ImproperlyConfigured(f"FLEETDECK_MISSION_END_HOOK={path!r} is not callable")
    return hook


class HookRunner:
    """Calls the hook on its own thread: a slow or failing mission side never stalls ingest."""

    def __init__(self, hook: MissionEndHook):
        import queue
        import threading

        self._hook = hook
        self._queue: queue.SimpleQueue[MissionEndRequested | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="mission-hook", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def submit(self, event: MissionEndRequested) -> None:
        self._queue.put(event)

    def stop(self, timeout_s: float = 5.0) -> None:
        self._queue.put(None)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while (event := self._queue.get()) is not None:
            try:
                self._hook(event)
            except Exception:  # a broken hook must not take the bridge down; it is logged in full
                log.exception("%s - mission-end hook failed for mission %s", event.drone_id, event.mission_id)
