"""What the controller node reads through the shared codecs: goal quaternions and scene-state stamps (issue 18).

The node is built in this process and its callbacks are called with messages through CDR; the codecs are
:mod:`ca3p_msgs_py.codecs` (tested on their own in tests/ca3p_msgs_py)."""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")  # noqa: F841

from ca3p_msgs_py.codecs.pose import pose_stamped  # noqa: E402
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.testing import cdr_round_trip  # noqa: E402

SCENE = "paper_scene4"
YEAR_2038_NS = 2_145_916_800 * 1_000_000_000


@pytest.fixture
def node():
    from ca3p_controller.node import ControllerNode

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        n = ControllerNode(context=context, parameter_overrides=[rclpy.parameter.Parameter("scene_file", value=SCENE)])
        n.errors = []
        n.get_logger().error = lambda text, **kw: n.errors.append(text)
        n.get_logger().warning = lambda text, **kw: n.errors.append(text)
        yield n
        n.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_goal_quaternion_of_any_norm_is_its_heading_and_an_overflowing_one_is_refused(node):
    goal = pose_stamped((0.15, 0.10, 0.0))
    goal.pose.orientation.z, goal.pose.orientation.w = 5.0, 5.0  # 90 deg, not normalised by the sender
    node.on_goal(cdr_round_trip(goal))
    assert node.supervisor.goal == pytest.approx((0.15, 0.10, math.pi / 2), abs=1e-12), node.errors
    node.supervisor.stop("test")
    bad = pose_stamped((0.15, 0.10, 0.0))
    o = bad.pose.orientation
    o.x = o.y = o.z = o.w = 1e300
    node.on_goal(cdr_round_trip(bad))
    assert "goal.pose.orientation" in node.errors[-1] and "norm" in node.errors[-1]


def test_a_target_stamped_in_the_future_is_not_taken_and_does_not_block_later_measurements(node):
    """Seen: a target stamp in 2038 stayed fresh for ever; and every later, true stamp was older, so ignored."""
    scene = load_scene(SCENE)
    target = scene.target.name
    now = node.get_clock().now().nanoseconds
    node.on_scene(cdr_round_trip(scene_to_markers(scene, now)))
    assert node.target_stamp == pytest.approx(now * 1e-9)
    node.on_scene(cdr_round_trip(scene_to_markers(scene, {target: YEAR_2038_NS})))
    assert node.target_stamp == pytest.approx(now * 1e-9)
    assert any("ahead" in e for e in node.errors), node.errors
    later = node.get_clock().now().nanoseconds + 1
    node.on_scene(cdr_round_trip(scene_to_markers(scene, later)))
    assert node.target_stamp == pytest.approx(later * 1e-9)
