"""``nav2_msgs/action/ComputePathToPose`` on the planner node over DDS: the node in its own process, this test an
``rclpy.action`` client. A good goal gets a path and error code 0; each refusal gets Nav2's code (the table in
docs/contract.md) from a real request; a goal while one plans is rejected at once; a cancel stops the search;
a ``/plan`` start left at PoseStamped's default is refused with a hint how to ask for the current pose."""

from __future__ import annotations

import math
import re
import time

import pytest
from ca3p_msgs_py.codecs.diagnostics import PLANNER_STATUS_NAME, find_status, values_from_status
from ca3p_msgs_py.codecs.pose import pose_stamped
from ca3p_msgs_py.ros.qos import qos_for
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.testing import wait_until

from ca3p_msgs_py import names

pytestmark = pytest.mark.ros

SCENE = "paper_scene1"  # a fixed hexagon at (0.25, 0.3) between the target's start and the goal
NEAR_GOAL = (0.25, 0.13, math.pi / 2)  # 8 cm straight ahead of the target, clear of everything: a quick plan


class ActionProbe:
    """The test's node (own context, spun in a thread): the action client, /plan, /diagnostics, parameters."""

    def __init__(self):
        import rclpy
        from ca3p_msgs_py.ros.spin import SpinThread
        from diagnostic_msgs.msg import DiagnosticArray
        from nav2_msgs.action import ComputePathToPose
        from nav_msgs.srv import GetPlan
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy, self.Action = rclpy, ComputePathToPose
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("planner_action_probe", context=self.context)
        self.client = ActionClient(self.node, ComputePathToPose, names.COMPUTE_PATH_TO_POSE_ACTION)
        self.plan_client = self.node.create_client(GetPlan, names.PLAN_SERVICE)
        self.statuses: list[tuple[str, dict]] = []
        self.diag_sub = self.node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag,
                                                      qos_for(names.DIAGNOSTICS))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spin = SpinThread(self.executor)

    def _on_diag(self, msg):
        st = find_status(msg, PLANNER_STATUS_NAME)
        if st is not None:
            self.statuses.append((st.message, values_from_status(st)))

    def goal(self, goal, start=None, planner_id: str = "", frame: str = names.WORLD_FRAME):
        g = self.Action.Goal(planner_id=planner_id, use_start=start is not None)
        g.goal = pose_stamped(goal, 0, frame_id=frame)
        if start is not None:
            g.start = pose_stamped(start, 0)
        return g

    @staticmethod
    def _wait(future, timeout: float, what: str):
        wait_until(future.done, timeout, what)
        return future.result()

    def send(self, goal):
        """Send a goal; its goal handle once the server has answered (accepted or not)."""
        assert self.client.wait_for_server(timeout_sec=20.0), "the action server did not appear"
        return self._wait(self.client.send_goal_async(goal), 20.0, "the goal's acceptance")

    def result(self, handle, timeout: float = 60.0):
        """(status, result) of an accepted goal."""
        answer = self._wait(handle.get_result_async(), timeout, "the goal's result")
        return answer.status, answer.result

    def plan(self, goal, timeout: float = 60.0):
        """(status, result) of a goal that must be accepted."""
        handle = self.send(goal)
        assert handle.accepted, "goal rejected"
        return self.result(handle, timeout)

    def set_params(self, **values):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        cli = self.node.create_client(SetParameters, "/ca3p_planner/set_parameters")
        assert cli.wait_for_service(timeout_sec=10.0)
        req = SetParameters.Request()
        for k, v in values.items():
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v)) if isinstance(v, float) \
                else ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(v))
            req.parameters.append(Parameter(name=k, value=pv))
        out = self._wait(cli.call_async(req), 10.0, "set_parameters")
        assert all(r.successful for r in out.results), out
        self.node.destroy_client(cli)

    def close(self):
        self.spin.stop()
        self.client.destroy()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def planner(processes):
    from ca3p_planner.node import READY_LOG

    proc = processes.start("ca3p-planner-node", name="planner", ros_args=[
        "-p", f"scene_file:={SCENE}", "-p", "seed:=1", "-p", "time_limit:=30.0"])
    assert processes.wait_for_log(proc, READY_LOG, 60.0), processes.logs()
    probe = ActionProbe()
    wait_until(lambda: probe.diag_sub.get_publisher_count() >= 1, 20.0, "the planner's /diagnostics publisher")
    yield probe, proc
    probe.close()


def test_a_good_goal_gets_a_path_and_each_refusal_nav2s_error_code(planner, processes):
    from action_msgs.msg import GoalStatus
    from nav2_msgs.action import ComputePathToPose

    R = ComputePathToPose.Result
    probe, proc = planner
    scene = load_scene(SCENE)
    hexagon = next(b for b in scene.obstacles if b.name == "hexagon")
    for planner_id in ("", "ca3p"):
        status, result = probe.plan(probe.goal(NEAR_GOAL, planner_id=planner_id))
        assert status == GoalStatus.STATUS_SUCCEEDED and result.error_code == R.NONE, (result.error_msg,
                                                                                      processes.logs())
        assert result.error_msg == "" and result.path.header.frame_id == names.WORLD_FRAME
        poses = result.path.poses
        assert len(poses) >= 2
        first, last = poses[0].pose.position, poses[-1].pose.position
        assert (first.x, first.y) == pytest.approx(scene.target.pose[:2], abs=1e-9)  # use_start false: from here
        assert math.hypot(last.x - NEAR_GOAL[0], last.y - NEAR_GOAL[1]) <= scene.goal.tolerance.position
        assert result.planning_time.sec + result.planning_time.nanosec * 1e-9 > 0.0
    # use_start: the path starts at the given start
    start = (0.25, 0.07, math.pi / 2)
    status, result = probe.plan(probe.goal(NEAR_GOAL, start=start))
    assert result.error_code == R.NONE, result.error_msg
    assert (result.path.poses[0].pose.position.x, result.path.poses[0].pose.position.y) == pytest.approx(start[:2])

    refusals = [
        (probe.goal(NEAR_GOAL, start=hexagon.pose), R.START_OCCUPIED, "invalid_start: .*overlaps the fixed"),
        (probe.goal((0.25, 0.3, 1.5708)), R.GOAL_OCCUPIED, "invalid_goal: .*hexagon"),
        (probe.goal(NEAR_GOAL, start=(0.6, 0.05, 1.57)), R.START_OUTSIDE_MAP, "invalid_start: .*outside the workspace"),
        (probe.goal((0.6, 0.45, 1.57)), R.GOAL_OUTSIDE_MAP, "invalid_goal: .*outside the workspace"),
        (probe.goal(NEAR_GOAL, frame="map"), R.TF_ERROR, "invalid_frame: goal.header.frame_id"),
        (probe.goal(NEAR_GOAL, planner_id="GridBased"), R.INVALID_PLANNER, "invalid_planner: .*ca3p, ca3p-s, rrtc"),
    ]
    for goal, code, words in refusals:
        status, result = probe.plan(goal)
        assert (status, result.error_code) == (GoalStatus.STATUS_ABORTED, code), (result.error_msg, words)
        assert re.match(words, result.error_msg), result.error_msg
        assert result.path.poses == [] and result.path.header.frame_id == names.WORLD_FRAME
    probe.set_params(time_limit=0.1, max_nodes=1_000_000)  # RRTc (no pushes) cannot get past the hexagon in time
    status, result = probe.plan(probe.goal(scene.goal.pose, planner_id="rrtc"))
    assert result.error_code == R.TIMEOUT and result.error_msg.startswith("timeout: "), result.error_msg
    probe.set_params(time_limit=30.0, max_nodes=10)
    status, result = probe.plan(probe.goal(scene.goal.pose))
    assert result.error_code == R.NO_VALID_PATH and result.error_msg.startswith("no_path: "), result.error_msg
    # every goal shares /plan's request counter and status
    wait_until(lambda: len(probe.statuses) >= 11, 10.0, "a planner status per goal")
    assert [v["request_id"] for _, v in probe.statuses[:11]] == list(range(1, 12))
    assert proc.poll() is None


def test_a_goal_while_one_plans_is_rejected_and_a_cancel_stops_the_search(planner, processes):
    from action_msgs.msg import GoalStatus
    from nav2_msgs.action import ComputePathToPose
    from nav_msgs.srv import GetPlan

    R = ComputePathToPose.Result
    probe, proc = planner
    scene = load_scene(SCENE)
    # a search that runs until its 120 s limit: RRTc, which never pushes, finds no way past the hexagon and the
    # boxes, and a 10 um goal tolerance on top (a compiled CA3P search can reach a goal within a second)
    probe.set_params(time_limit=120.0, max_nodes=1_000_000, position_tolerance=1e-5)
    long = probe.send(probe.goal(scene.goal.pose, planner_id="rrtc"))
    assert long.accepted
    second = probe.send(probe.goal(NEAR_GOAL))
    assert not second.accepted  # at once: the goal response, not a result after the first plan
    request = GetPlan.Request(start=pose_stamped(scene.target.pose, 0), goal=pose_stamped(NEAR_GOAL, 0))
    answer = probe._wait(probe.plan_client.call_async(request), 20.0, "the /plan answer while an action plans")
    assert answer.plan.poses == []
    wait_until(lambda: any(v["code"] == "busy" for _, v in probe.statuses), 10.0, "the busy status of /plan")
    time.sleep(3.0)  # let the search run a while (as the worker's warm-up is long done): the cancel must stop it

    cancel = probe._wait(long.cancel_goal_async(), 20.0, "the cancel response")
    assert len(cancel.goals_canceling) == 1
    status, result = probe.result(long, 30.0)  # far less than the 120 s the search had left
    assert status == GoalStatus.STATUS_CANCELED, (status, result.error_msg)
    assert result.error_code == R.UNKNOWN and result.error_msg.startswith("cancelled: "), result.error_msg
    # the node plans on (a fresh worker) and takes goals again
    probe.set_params(position_tolerance=0.0)
    status, result = probe.plan(probe.goal(NEAR_GOAL))
    assert status == GoalStatus.STATUS_SUCCEEDED and result.error_code == R.NONE, (result.error_msg, processes.logs())
    assert proc.poll() is None


def test_a_get_plan_start_left_at_its_default_is_refused_with_how_to_ask_for_the_current_pose(planner):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan

    probe, _ = planner
    assert probe.plan_client.wait_for_service(timeout_sec=20.0)
    request = GetPlan.Request(start=PoseStamped(), goal=pose_stamped(NEAR_GOAL, 0))
    request.start.header.frame_id = names.WORLD_FRAME
    answer = probe._wait(probe.plan_client.call_async(request), 30.0, "the /plan answer")
    assert answer.plan.poses == []
    wait_until(lambda: probe.statuses, 10.0, "the planner status")
    message, values = probe.statuses[-1]
    assert values["code"] == "invalid_start" and "outside the workspace" in message, message
    assert "all-zero quaternion (orientation.w = 0)" in message, message
