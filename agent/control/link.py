"""Ground-link watchdog: has the ground station gone silent for too long?

The ground publishes heartbeats and every command also proves the link is alive; both reach the
watchdog only once their signature verified (agent/auth.py), so no forgery holds it off. Nothing is
judged before the first ground message (an agent started before its ground station is not "lost"),
and the action is taken once per silence: when the ground comes back it is logged, and the
operator decides what the drone does next.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class GroundLink:
    """Tracks ground activity; ``timeout_s`` 0 disables the watchdog."""

    def __init__(self, timeout_s: float, clock: Callable[[], float] = time.monotonic):
        self.timeout_s = timeout_s
        self._clock = clock
        self._last_heard: float | None = None
        self.lost = False

    def heard(self) -> float | None:
        """Record ground activity; returns how long the link had been lost, if it had."""
        now = self._clock()
        restored_after = None
        if self.lost and self._last_heard is not None:
            restored_after = now - self._last_heard
        self._last_heard = now
        self.lost = False
        return restored_after

    def silence_s(self) -> float | None:
        """Seconds since the ground was last heard, or None before the first message."""
        return None if self._last_heard is None else self._clock() - self._last_heard

    def check(self, airborne: bool) -> bool:
        """True exactly once per silence: the ground was heard, has been silent for longer than
        the timeout, and the drone is ``airborne`` (the only case where acting matters)."""
        silence = self.silence_s()
        if self.timeout_s <= 0 or self.lost or silence is None or not airborne:
            return False
        if silence < self.timeout_s:
            return False
        self.lost = True
        return True
