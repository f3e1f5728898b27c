"""Stopping a ROS 2 process on a signal, against real rclpy in this process."""

from __future__ import annotations

import os
import signal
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
            # next rclpy call here would raise (the CI failure's cause).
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
