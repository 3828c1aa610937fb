"""QoS profiles of the contract; a latched plan reaches a subscriber that joins late (over DDS)."""

from __future__ import annotations

import time

import pytest
from ca3p_msgs_py.ros import qos
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from ca3p_msgs_py import names


def test_every_topic_of_the_contract_has_a_profile():
    topics = {v for k, v in vars(names).items() if k.isupper() and isinstance(v, str)
              and not k.endswith(("_FRAME", "_SERVICE", "_ACTION")) and not k.startswith("NS_")
              and k not in ("PLAN_SERVICE", "SIM_RESET", "CONTROLLER_STOP", "CONTROLLER_PAUSE")}
    assert topics == set(qos.TOPIC_QOS)
    assert qos.qos_for("/" + names.PLAN_PATH) is qos.LATCHED_QOS
    with pytest.raises(KeyError, match="not in the CA3P contract"):
        qos.qos_for("chatter")


def test_profiles():
    s, latched, rel = qos.SENSOR_QOS, qos.LATCHED_QOS, qos.RELIABLE_QOS
    assert (s.reliability, s.durability, s.history, s.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, 1)
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    assert (rel.reliability, rel.durability) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    for topic in (names.CAMERA_IMAGE, names.CAMERA_INFO):
        assert qos.qos_for(topic) is s
    for topic in (names.PLAN_PATH, names.PLAN_CONTROL, names.PLAN_MARKERS, names.CAMERA_POSE):
        assert qos.qos_for(topic) is latched
    for topic in (names.PUSHER_COMMAND, names.DIAGNOSTICS, names.SCENE_STATE, names.GOAL_POSE):
        assert qos.qos_for(topic) is rel


@pytest.mark.ros
def test_latched_plan_reaches_a_late_subscriber():
    import rclpy
    from ca3p_msgs_py.codecs.plan_msgs import path_to_poses, plan_to_path
    from ca3p_msgs_py.scene_io import load_scene
    from ca3p_msgs_py.testing import synthetic_plan
    from nav_msgs.msg import Path
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    plan = synthetic_plan(load_scene("paper_scene2"), n=5, plan_id=123_456_789)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        talker = rclpy.create_node("ca3p_test_latched_pub", context=ctx)
        pub = talker.create_publisher(Path, "ca3p_test/" + names.PLAN_PATH, qos.LATCHED_QOS)
        pub.publish(plan_to_path(plan))  # before anyone listens
        time.sleep(0.2)
        listener = rclpy.create_node("ca3p_test_latched_sub", context=ctx)
        got = []
        listener.create_subscription(Path, "ca3p_test/" + names.PLAN_PATH, got.append, qos.LATCHED_QOS)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(talker)
        ex.add_node(listener)
        deadline = time.monotonic() + 15.0
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert got, "the latched path did not reach the late subscriber within 15 s"
    plan_id, poses = path_to_poses(got[0])
    assert plan_id == plan.plan_id and [p[:2] for _, p in poses] == [s.pose[:2] for s in plan.steps]
