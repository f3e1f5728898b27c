"""Spinning a ROS 2 node until SIGINT or SIGTERM, then stopping it in the order that does not hang.

``rclpy.init()`` installs signal handlers that shut the context down from rclpy's own signal
thread, whatever the executor is doing at that moment. The node then fails in the call it was in
(creating a wait set, taking a message, creating a node during start-up: seen as tracebacks and
exit status 1 on Ctrl-C). The bridge, when it was written, deadlocked in ``destroy_node`` when its
context was shut down while it spun, and a temperature sensor still running 10 s after Ctrl-C in
CI was most likely the same. So every Fleetdeck ROS 2 process takes the two signals itself.
:class:`StopRequest` only records that a stop was asked for; :func:`spin_until_stopped` sees it
within ``poll_s``; then :func:`shut_down` stops the executor, the node and the context, in that
order, from the thread that spun them. rclpy is imported lazily so that a process can install its
handlers before paying for the import.
"""

from __future__ import annotations

import signal
import threading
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
        self.signal: int | None = None

    def __enter__(self) -> StopRequest:
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)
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

    def is_set(self) -> bool:
        return self._event.is_set()


def init_ros(context: Context | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers (the caller holds a :class:`StopRequest`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)


def spin_until_stopped(
    executor: Executor, stop: StopRequest | threading.Event, poll_s: float = POLL_S
) -> None:
    """Run callbacks until ``stop`` is set; returns after the callback in progress has finished."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=poll_s)


def shut_down(executor: Executor, node: Node, context: Context | None = None) -> None:
    """Executor, node, context: the one order in which none of them waits for another forever."""
    import rclpy

    executor.shutdown(timeout_sec=5.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
