"""What the planner node reads over DDS: non-unit quaternions, future stamps, far-away bodies (issue 18)."""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")  # noqa: F841  (installed by make test; a clear skip reason otherwise)

from ca3p_msgs_py.codecs.plan_request import make_plan_request  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.testing import ProcessGroup  # noqa: E402
from test_planner_node import Client, _assert_failure, _planner, ros  # noqa: E402, F401

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures("ros")]  # ros: rclpy.init in this process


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

