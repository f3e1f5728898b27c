"""Stopping a ROS 2 process on a signal, against real rclpy in this process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from agent.ros_spin import StopRequest, init_ros, shut_down, spin_until_stopped


@pytest.mark.timeout(30)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_callback_ends_the_spin_and_rclpy_stays_up_until_shut_down(signum: int) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    seen: dict[str, object] = {}
    context = Context()
    before = signal.getsignal(signum)
    with StopRequest() as stop:
        init_ros(context)
        node = rclpy.create_node("ros_spin_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def callback() -> None:
            if "ok" in seen:
                return
            os.kill(os.getpid(), signum)
            # rclpy's own handler would shut the context down from its thread meanwhile, and the
            # next rclpy call here would raise.
            time.sleep(0.3)
            seen["ok"] = context.ok()
            seen["topic"] = node.create_publisher(String, "/ros_spin_test", 1).topic_name

        node.create_timer(0.01, callback)
        spin_until_stopped(executor, stop)
        seen["ok_after_spin"] = context.ok()
        shut_down(executor, node, context)
    assert stop.signal == signum
    assert seen == {"ok": True, "topic": "/ros_spin_test", "ok_after_spin": True}
    assert not context.ok()
    assert signal.getsignal(signum) is before, "the process's own handler is back after the block"


#: Spins an EventsExecutor with spin_until_stopped on one thread and publishes from another to a
#: subscription of the same node: the publishes must all return and every message must arrive.
_PUBLISH_WHILE_EVENTS_SPIN = """
import threading, time
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from std_msgs.msg import String
from agent.ros_spin import init_ros, shut_down, spin_until_stopped

context = Context()
init_ros(context)
node = rclpy.create_node("publish_while_events_spin", context=context)
received = []
node.create_subscription(String, "/publish_while_events_spin", lambda m: received.append(m.data), 100)
publisher = node.create_publisher(String, "/publish_while_events_spin", 100)
executor = EventsExecutor(context=context)
executor.add_node(node)
stop = threading.Event()
spinner = threading.Thread(target=spin_until_stopped, args=(executor, stop, 0.05))
spinner.start()
for i in range(50):
    publisher.publish(String(data=str(i)))
deadline = time.monotonic() + 10
while len(received) < 50 and time.monotonic() < deadline:
    time.sleep(0.01)
stop.set()
spinner.join(5)
shut_down(executor, node, context)
print(len(received))
"""


@pytest.mark.timeout(60)
def test_a_thread_that_does_not_spin_can_publish_while_an_events_executor_spins_once_in_a_loop() -> None:
    """The bridge publishes commands and heartbeats from its own threads while ``ros`` spins an
    EventsExecutor through :func:`spin_until_stopped`. Run in a child process: were a publish
    to block, the child is killed at the timeout instead of hanging this run."""
    done = subprocess.run(
        [sys.executable, "-c", _PUBLISH_WHILE_EVENTS_SPIN],
        check=False,
        capture_output=True,
        text=True,
        timeout=40,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "50", done.stdout
