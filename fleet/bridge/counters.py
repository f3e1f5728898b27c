"""Thread-safe counters flushed to ``fd:bridge:counters``, and a log that a flood cannot flood
(:class:`~agent.ratelog.RateLimitedLog`, shared with the agent)."""

from __future__ import annotations

import threading
from collections import Counter

from agent.ratelog import RateLimitedLog

__all__ = ["Counters", "RateLimitedLog"]


class Counters:
    """Counts by name from several threads; :meth:`take` hands the increments since the last call
    to whoever writes them (HINCRBY), :meth:`totals` keeps the running totals for this process."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: Counter[str] = Counter()
        self._totals: Counter[str] = Counter()

    def incr(self, name: str, amount: int = 1) -> None:
        with self._lock:
            self._pending[name] += amount
            self._totals[name] += amount

    def take(self) -> dict[str, int]:
        with self._lock:
            pending, self._pending = self._pending, Counter()
        return dict(pending)

    def totals(self) -> dict[str, int]:
        with self._lock:
            return dict(self._totals)
