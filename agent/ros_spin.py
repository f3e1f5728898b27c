"""Spinning a ROS 2 node until SIGINT or SIGTERM, then stopping it in the order that does not hang.

``rclpy.init()`` installs signal handlers that shut the context down from rclpy's own signal
thread, whatever the executor is doing at that moment. The node then fails in the call it was in
(creating a wait set, taking a message, creating a node during start-up: seen as tracebacks and
exit status 1 on Ctrl-C), and a context shut down while its executor spins can deadlock the next
``destroy_node``. So every Fleetdeck ROS 2 process takes the two signals itself.
:class:`StopRequest` only records that a stop was asked for; :func:`spin_until_stopped` sees it
within ``poll_s``; then :func:`shut_down` stops the executor, the node and the context, in that
order, from the thread that spun them. rclpy is imported lazily so that a process can install its
handlers before paying for the import.

A stop must never be a ``KeyboardInterrupt`` during start-up either: libraries swallow it. pymavlink
imports numpy inside a bare ``except:`` (``pymavlink/mavextra.py``), so a SIGINT that arrives in the
tenth of a second numpy takes to import is lost, and the process then runs until it is killed. A
process therefore enters :class:`StopRequest` first, before its heavy imports. Until it has
something to wind down it stays inside :meth:`StopRequest.exiting_at_once`: a stop then ends the
process at once with one line and exit status 0, instead of waiting for an import that takes a
second to finish. That block must end before the first ROS 2 participant is created (an abrupt
exit would leave its shared-memory files behind); from there on the flag is checked. A supervisor
may start the process with the two signals blocked (:mod:`agent.launch.supervisor`): entering
:class:`StopRequest` unblocks them, so a stop asked for before the handlers existed is handled
then, instead of killing the process halfway through its interpreter's start.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rclpy.context import Context
    from rclpy.executors import Executor
    from rclpy.node import Node

#: How long a stop request can wait for the executor to come back from ``spin_once``.
POLL_S = 0.1
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """SIGINT and SIGTERM as a flag, installed for as long as the ``with`` block runs.

    The handlers only set an event: Python runs them in the main thread between bytecodes, which
    may be in the middle of an rclpy callback, so they must not touch ROS 2 themselves.
    """

    def __init__(self) -> None:
        self._event = threading.Event()
        self._previous: dict[int, Any] = {}
        self._exit_as: str | None = None
        self.signal: int | None = None

    def __enter__(self) -> StopRequest:
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)
        # Held (blocked) by whoever started us until now: a pending one is handled right here.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        for sig, handler in self._previous.items():
            if handler is not None:  # None: a handler set outside Python, which cannot be put back
                signal.signal(sig, handler)
        self._previous.clear()

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = signum
        self._event.set()
        if self._exit_as is not None:
            self._exit_now()

    @contextmanager
    def exiting_at_once(self, who: str) -> Iterator[None]:
        """Within this block a stop ends the process at once: one line ``WHO: stopped by SIGINT
        during start-up`` on stderr, exit status 0. For start-up steps that leave nothing to wind
        down (imports, reading the configuration, waiting for a flight controller)."""
        self._exit_as = who
        try:
            if self.is_set():
                self._exit_now()
            yield
        finally:
            self._exit_as = None

    def _exit_now(self) -> None:
        # os._exit, not SystemExit: an exception raised here could be swallowed like the
        # KeyboardInterrupt above. The one line is written straight to the file descriptor.
        os.write(2, f"{self._exit_as}: stopped by {self.name()} during start-up\n".encode())
        os._exit(0)

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Block until a stop is requested or ``timeout_s`` passes; True when it was requested."""
        return self._event.wait(timeout_s)

    def name(self) -> str:
        """The signal that asked for the stop (``SIGINT``), for a log line."""
        return signal.Signals(self.signal).name if self.signal is not None else "a stop request"


def init_ros(context: Context | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers (the caller holds a :class:`StopRequest`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)


def spin_until_stopped(
    executor: Executor, stop: StopRequest | threading.Event, poll_s: float = POLL_S
) -> None:
    """Run callbacks until ``stop`` is set; returns after the callback in progress has finished.

    ``spin_once`` in a loop, never ``executor.spin()``: with rclpy 9.1.2, ``EventsExecutor.spin()``
    runs no callback at all (no timer, no subscription), a ``publish()`` from another thread on a
    topic the same executor subscribes to then blocks forever, and nothing can end it from another
    thread. Spun this way, an EventsExecutor runs every callback, and other threads may publish
    while it spins (``agent/tests/test_ros_spin.py``): the bridge does both."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=poll_s)


def shut_down(executor: Executor, node: Node, context: Context | None = None) -> None:
    """Executor, node, context: the one order in which none of them waits for another forever."""
    import rclpy

    executor.shutdown(timeout_sec=5.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
