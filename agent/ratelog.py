"""A log that a flood cannot flood: garbage at thousands of messages a second costs a line every
few seconds. Shared by the agent and the bridge."""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable


class RateLimitedLog:
    """Logs the first occurrence of each key, then at most one line per ``interval_s`` saying
    how many were suppressed, so garbage at 5,000 msg/s costs a line every few seconds."""

    def __init__(
        self,
        logger: logging.Logger,
        interval_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self._logger = logger
        self._interval = interval_s
        self._clock = clock
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()

    def log(self, level: int, key: str, message: str, *, exc_info: bool = False) -> bool:
        """Log ``message`` unless ``key`` was logged less than ``interval_s`` ago; returns whether
        it was logged."""
        now = self._clock()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self._interval:
                self._suppressed[key] += 1
                return False
            self._last[key] = now
            suppressed = self._suppressed.pop(key, 0)
        if suppressed:
            message = f"{message} ({suppressed} similar messages suppressed)"
        self._logger.log(level, "%s", message, exc_info=exc_info)
        return True
