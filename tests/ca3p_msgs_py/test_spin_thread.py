"""``SpinThread``: an executor spun in a background thread delivers messages and stops without an error in the
thread, however soon after a callback it is stopped and its node destroyed (marker ``ros``, real rclpy)."""

from __future__ import annotations

import threading

import pytest
from ca3p_msgs_py.testing import wait_until

pytestmark = pytest.mark.ros


def test_spin_thread_delivers_and_stops_cleanly_ten_times():
    import rclpy
    from ca3p_msgs_py.ros.spin import SpinThread
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Int32

    errors = []
    previous_hook = threading.excepthook
    threading.excepthook = errors.append
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        for k in range(10):
            node = rclpy.create_node(f"spin_thread_test_{k}", context=context)
            got = []
            node.create_subscription(Int32, "spin_thread_test", got.append, 10)
            pub = node.create_publisher(Int32, "spin_thread_test", 10)
            node.create_timer(0.01, lambda pub=pub: pub.publish(Int32(data=1)))
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            spin = SpinThread(executor, name=f"spin_{k}")
            wait_until(lambda got=got: len(got) >= 3, 10.0, "three messages through the spun executor")
            spin.stop()
            assert not spin.thread.is_alive()
            node.destroy_node()
    finally:
        threading.excepthook = previous_hook
        rclpy.try_shutdown(context=context)
    assert not errors, [f"{e.thread.name}: {e.exc_value!r}" for e in errors]
