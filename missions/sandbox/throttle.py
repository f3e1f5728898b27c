"""The trace's rate limit, used on both sides of the pipe: the sandbox coalesces its steps with it, the
supervisor enforces it again on what arrives (a sandbox that escaped its code could send anything).

A token bucket: ``rate`` steps a second with a burst of two seconds' worth. A step over the budget
is not lost outright: the latest step of each subroutine is kept and sent as soon as the budget
allows, so the trace always ends on the line each subroutine reached; the others are counted.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

Step = tuple[int, int, str]  # (at_ms, line, subroutine)


class TraceThrottle:
    def __init__(self, rate: float, clock: Callable[[], float] = time.monotonic):
        self._rate = rate
        self._burst = max(1.0, 2 * rate)
        self._tokens = self._burst
        self._clock = clock
        self._last = clock()
        self._lock = threading.Lock()
        self._ready: list[Step] = []
        self._latest: dict[str, Step] = {}
        #: Steps that were neither recorded nor kept as the latest of their subroutine.
        self.coalesced = 0

    def _refill(self) -> None:
        now = self._clock()
        self._tokens = min(self._burst, self._tokens + (now - self._last) * self._rate)
        self._last = now

    def offer(self, step: Step) -> None:
        with self._lock:
            self._refill()
            sub = step[2]
            if self._tokens >= 1 and sub not in self._latest:
                self._tokens -= 1
                self._ready.append(step)
            else:
                if sub in self._latest:
                    self.coalesced += 1
                self._latest[sub] = step

    def take(self) -> list[Step]:
        """The steps to record now, in time order (the kept latest ones when the budget allows)."""
        with self._lock:
            self._refill()
            for sub, step in sorted(self._latest.items(), key=lambda item: item[1][0]):
                if self._tokens < 1:
                    break
                self._tokens -= 1
                self._ready.append(step)
                del self._latest[sub]
            ready, self._ready = self._ready, []
            return sorted(ready, key=lambda s: s[0])

    def flush(self) -> list[Step]:
        """Everything still held, ignoring the budget (the end of a run)."""
        with self._lock:
            ready = self._ready + list(self._latest.values())
            self._ready, self._latest = [], {}
            return sorted(ready, key=lambda s: s[0])
