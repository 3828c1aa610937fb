"""What the planner node reads over DDS: non-unit quaternions, future stamps, far-away bodies (issue 18)."""

from __future__ import annotations

import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")  # noqa: F841  (installed by make test; a clear skip reason otherwise)

from ca3p_msgs_py.codecs.plan_request import make_plan_request  # noqa: E402
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.testing import ProcessGroup  # noqa: E402
from test_planner_node import Client, _assert_failure, _planner, ros  # noqa: E402, F401

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures("ros")]  # ros: rclpy.init in this process
YEAR_2038_NS = 2_145_916_800 * 1_000_000_000


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)


def test_a_goal_quaternion_of_any_norm_is_planned_at_its_heading_and_an_overflowing_one_is_refused(tmp_path):
    """Seen: a goal (0, 0, 5, 5) was planned at 134 deg; it means 90 deg. (1e300, ...) was planned, ``ok``."""
    scene = load_scene("paper_scene0")
    goal = scene.goal.pose
    with ProcessGroup(log_dir=tmp_path) as group:
        _planner(group, "scene_file:=paper_scene0", "seed:=3", "time_limit:=30.0")
        client = Client(scene)
        try:
            req = make_plan_request(goal)
            req.goal.pose.orientation.z, req.goal.pose.orientation.w = 5.0, 5.0
            resp, (status, values) = client.call(req, timeout=120.0)
            assert values["goal_theta"] == pytest.approx(math.pi / 2, abs=1e-9), (values, status.message)
            assert values["code"] == "ok" and len(resp.plan.poses) > 10, (values, status.message)
            last = resp.plan.poses[-1].pose.orientation
            assert abs(math.remainder(_yaw(last) - math.pi / 2, 2 * math.pi)) <= scene.goal.tolerance.angle

            req = make_plan_request(goal)
            o = req.goal.pose.orientation
            o.x = o.y = o.z = o.w = 1e300
            _assert_failure(client.call(req), "invalid_goal", r"goal\.pose\.orientation.*norm")
            req = make_plan_request(goal, start=scene.target.pose)
            o = req.start.pose.orientation
            o.x = o.y = o.z = o.w = 1e300
            _assert_failure(client.call(req), "invalid_start", r"start\.pose\.orientation.*norm")
        finally:
            client.close()


def test_a_future_stamp_does_not_keep_the_target_fresh_and_a_far_body_is_not_taken(tmp_path):
    """Seen: a target stamped in 2038, then silence, stayed fresh for ever; a fixed block reported at -1e300 was
    taken and silently left the plan (a goal where it stands was planned)."""
    scene = load_scene("paper_scene1")
    fixed = scene.fixed_obstacles[0]
    with ProcessGroup(log_dir=tmp_path) as group:
        planner = _planner(group, "scene_file:=paper_scene1", "time_limit:=10.0", "target_stale_s:=1.0")
        client = Client(scene)
        try:
            outside = make_plan_request((5.0, 0.45, 1.5708))  # refused at once: shows the scene source
            _, (_, values) = client.call(outside)
            deadline = time.monotonic() + 20.0
            while values["scene_source"] != "topic" and time.monotonic() < deadline:
                time.sleep(0.2)
                _, (_, values) = client.call(outside)
            assert values["scene_source"] == "topic", values

            client.publishing = False
            for _ in range(3):
                now = client.node.get_clock().now().nanoseconds
                stamps = {b.name: now for b in scene.obstacles} | {scene.target.name: YEAR_2038_NS}
                client.scene_pub.publish(scene_to_markers(scene, stamps))
                time.sleep(0.2)
            time.sleep(2.0)  # silence: twice target_stale_s
            _assert_failure(client.call(make_plan_request(scene.goal.pose), timeout=120.0), "stale_scene",
                            r"target.*old.*refused.*ahead")
            assert planner.wait_for_output("ahead of", 10.0), group.logs()

            far = scene_to_markers(scene, 0)
            next(m for m in far.markers if m.id == fixed.marker_id).pose.position.x = -1e300

            def publish_far():  # fresh stamps: only the block's pose is wrong
                sec, nanosec = divmod(client.node.get_clock().now().nanoseconds, 1_000_000_000)
                for m in far.markers:
                    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
                client.scene_pub.publish(far)

            client.node.create_timer(0.1, publish_far)
            time.sleep(1.0)
            goal_in_fixed = (fixed.pose[0], fixed.pose[1], 1.5708)
            _assert_failure(client.call(make_plan_request(goal_in_fixed), timeout=120.0), "invalid_goal", fixed.name)
        finally:
            client.close()
