"""The mission side's hook: what the bridge calls when the status updater asks a mission to end.

The mission framework names its own function with ``FLEETDECK_MISSION_END_HOOK``; the default
only logs. Every request is also published on ``fd:events``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from django.core.exceptions import ImproperlyConfigured
from django.utils.module_loading import import_string

from fleet.domain.events import MissionEndRequested

log = logging.getLogger("fleet.bridge.hooks")

MissionEndHook = Callable[[MissionEndRequested], None]


def log_mission_end(event: MissionEndRequested) -> None:
    """Default hook: nothing ends missions yet, so say what should have happened."""
    log.warning(
        "%s - mission %s should end (%s): %s; no mission-end hook is configured",
        event.drone_id,
        event.mission_id,
        event.cause,
        event.detail,
    )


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
