"""The bridge's threads live as long as the bridge: one that dies ends the whole process.

A bridge with one dead thread is worse than no bridge: with its Redis writer gone the fleet looks
frozen and every command is refused, yet the monitor thread goes on publishing the ground
heartbeat, so the drones never take their link-loss action and no supervisor restarts the process.

:class:`ThreadWatch` notices a death two ways: an uncaught exception, through
:func:`threading.excepthook` (at once, with the traceback logged), and a thread that ended without
one (a ``SystemExit`` raised in it, which ``threading`` ignores silently, or a loop that returned),
by :meth:`ThreadWatch.check`, which the bridge's main thread calls every second. Either way the
callback runs once, with the thread's name; the bridge then silences its heartbeat and stops.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from typing import Any

log = logging.getLogger("fleet.bridge")


class ThreadWatch:
    """Watches a set of threads until :meth:`stopping` says their end is expected."""

    def __init__(self, on_death: Callable[[str], None]):
        self._on_death = on_death
        self._threads: set[threading.Thread] = set()
        self._lock = threading.Lock()
        self._stopping = False
        self._dead: str | None = None
        self._previous_hook: Callable[[Any], object] | None = None

    @property
    def dead(self) -> str | None:
        """The name of the first watched thread that died, if one did."""
        return self._dead

    def watch(self, threads: Iterable[threading.Thread]) -> None:
        self._threads.update(threads)

    def install(self) -> None:
        """Route uncaught exceptions of every thread through this watch (the process's hook)."""
        self._previous_hook = threading.excepthook
        threading.excepthook = self._excepthook

    def uninstall(self) -> None:
        if self._previous_hook is not None:
            threading.excepthook = self._previous_hook
            self._previous_hook = None

    def stopping(self) -> None:
        """From now on threads end because they were told to."""
        with self._lock:
            self._stopping = True

    def check(self) -> None:
        """Report a watched thread that is no longer alive (one that ended without an exception)."""
        for thread in self._threads:
            if not thread.is_alive():
                self._died(thread.name, "ended")
                return

    def _excepthook(self, args: Any) -> None:
        thread = args.thread
        if thread not in self._threads:
            (self._previous_hook or threading.__excepthook__)(args)
            return
        log.critical(
            "bridge thread %r died: stopping the bridge",
            thread.name,
            exc_info=(args.exc_type, args.exc_value, args.exc_traceback),
        )
        self._died(thread.name, "raised")

    def _died(self, name: str, how: str) -> None:
        with self._lock:
            if self._stopping or self._dead is not None:
                return
            self._dead = name
        if how == "ended":
            log.critical("bridge thread %r ended on its own: stopping the bridge", name)
        self._on_death(name)
