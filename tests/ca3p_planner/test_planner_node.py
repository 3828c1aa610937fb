"""The /plan service over DDS: the planner node in its own process, this test as the client."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")  # noqa: F841  (installed by make test; a clear skip reason otherwise)

from ca3p_msgs_py.codecs.diagnostics import PLANNER_STATUS_NAME, find_status, values_from_status  # noqa: E402
from ca3p_msgs_py.codecs.plan_request import make_plan_request  # noqa: E402
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers  # noqa: E402
from ca3p_msgs_py.codecs.time import time_to_ns  # noqa: E402
from ca3p_msgs_py.environment import ros_environment  # noqa: E402
from ca3p_msgs_py.ros.qos import LATCHED_QOS, qos_for  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.testing import ProcessGroup  # noqa: E402

from ca3p_msgs_py import names  # noqa: E402

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]


class Client:
    """A client node in the test process: publishes the scene, calls /plan, collects outputs."""

    def __init__(self, scene, scene_topic=names.SCENE_STATE, service=names.PLAN_SERVICE):
        from ca3p_msgs_py.ros.spin import SpinThread
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.srv import GetPlan
        from rclpy.executors import SingleThreadedExecutor
        from trajectory_msgs.msg import JointTrajectory
        from visualization_msgs.msg import MarkerArray

        self.scene = scene
        self.node = rclpy.create_node(f"test_client_{abs(hash(service)) % 10000}")
        self.scene_pub = self.node.create_publisher(MarkerArray, scene_topic, qos_for(names.SCENE_STATE))
        self.publishing = True
        self.published_to_planner = 0  # scene messages published while the planner was subscribed
        self.controls, self.statuses = [], []
        self.node.create_subscription(JointTrajectory, names.PLAN_CONTROL, self.controls.append, LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos_for(names.DIAGNOSTICS))
        self.client = self.node.create_client(GetPlan, service)
        self.node.create_timer(0.1, self._publish_scene)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spin = SpinThread(self.executor)

    def _on_diag(self, msg):
        st = find_status(msg, PLANNER_STATUS_NAME)
        if st is not None:
            self.statuses.append((st, values_from_status(st)))

    def _publish_scene(self):
        if self.publishing:
            stamp = self.node.get_clock().now().nanoseconds
            self.scene_pub.publish(scene_to_markers(self.scene, stamp))
            if self.scene_pub.get_subscription_count() > 0:
                self.published_to_planner += 1

    def wait_for_scene_delivery(self, messages: int = 5, timeout: float = 30.0) -> None:
        """Until ``messages`` scene messages went out with the planner subscribed (its first request must
        plan from the topic, not the file)."""
        deadline = time.monotonic() + timeout
        while self.published_to_planner < messages and time.monotonic() < deadline:
            time.sleep(0.02)
        assert self.published_to_planner >= messages, "the planner never subscribed to the scene topic"

    def call(self, request, timeout=60.0):
        assert self.client.wait_for_service(timeout_sec=20.0), "the /plan service did not appear"
        n_before = len(self.statuses)
        future = self.client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert future.done(), "no /plan response in time"
        while len(self.statuses) <= n_before and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(self.statuses) > n_before, "no planner status on /diagnostics"
        return future.result(), self.statuses[-1]

    def close(self):
        self.spin.stop()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _planner(group, *params, remaps=()):
    args = []
    for p in params:
        args += ["-p", p]
    for r in remaps:
        args += ["-r", r]
    proc = group.start("ca3p-planner-node", name=f"planner_{len(group.processes)}", ros_args=args)
    assert proc.wait_for_output("planner_node ready", 30.0), group.logs()
    return proc


def _set_params(node_name, **values):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    node = rclpy.create_node("test_param_client")
    try:
        cli = node.create_client(SetParameters, f"/{node_name}/set_parameters")
        assert cli.wait_for_service(timeout_sec=10.0)
        req = SetParameters.Request()
        for k, v in values.items():
            if isinstance(v, str):
                pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
            elif isinstance(v, float):
                pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
            else:
                pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(v))
            req.parameters.append(Parameter(name=k, value=pv))
        fut = cli.call_async(req)
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
        assert fut.done() and all(r.successful for r in fut.result().results), fut.result()
    finally:
        node.destroy_node()


def _assert_failure(resp_status, code, words):
    resp, (status, values) = resp_status
    assert len(resp.plan.poses) == 0
    assert values["code"] == code, (values, status.message)
    assert re.search(words, status.message), status.message
    return values


def test_plan_service_good_and_bad_requests(ros, tmp_path):
    scene = load_scene("paper_scene0")
    goal = scene.goal.pose
    with ProcessGroup(log_dir=tmp_path) as group:
        _planner(group, "scene_file:=paper_scene0", "seed:=3", "time_limit:=30.0", "target_stale_s:=1.0")
        client = Client(scene)
        try:
            # a good request: start = the target's current pose (zero quaternion)
            client.wait_for_scene_delivery()
            resp, (status, values) = client.call(make_plan_request(goal))
            poses = resp.plan.poses
            assert len(poses) > 10, group.logs()
            last = poses[-1].pose
            yaw = 2 * math.atan2(last.orientation.z, last.orientation.w)
            assert math.hypot(last.position.x - goal[0], last.position.y - goal[1]) <= scene.goal.tolerance.position
            assert abs(math.remainder(yaw - goal[2], 2 * math.pi)) <= scene.goal.tolerance.angle
            assert values["code"] == "ok" and values["request_id"] == 1 and values["scene_source"] == "topic"
            assert values["goal_y"] == pytest.approx(goal[1])
            plan_id = time_to_ns(resp.plan.header.stamp)
            assert values["plan_id"] == plan_id and values["nodes"] > 0 and values["path_length_m"] > 0.3
            deadline = time.monotonic() + 10
            def have_control():
                return any(time_to_ns(c.header.stamp) == plan_id for c in client.controls)

            while not have_control() and time.monotonic() < deadline:
                time.sleep(0.05)
            control = next(c for c in client.controls if time_to_ns(c.header.stamp) == plan_id)
            assert len(control.points) == len(poses)
            assert list(control.joint_names[:3]) == ["x", "y", "theta"]
            assert "box_1/x" in control.joint_names

            # bad requests: each an empty path, the documented code and a message naming it
            bad = make_plan_request(goal, start=(0.6, 0.05, 1.57))
            _assert_failure(client.call(bad), "invalid_start", "workspace")
            bad = make_plan_request(goal)
            bad.goal.pose.position.x = float("nan")
            _assert_failure(client.call(bad), "invalid_goal", "(?i)nan|finite")
            bad = make_plan_request(goal)
            bad.goal.header.frame_id = "map"
            _assert_failure(client.call(bad), "invalid_frame", "frame")
            bad = make_plan_request((0.25, 0.25, 1.2566), start=scene.obstacles[1].pose)
            _assert_failure(client.call(bad), "invalid_start", "overlaps")
            # a search that cannot finish in its time limit: RRTc never pushes, so it finds no way through the row
            # of boxes (the compiled CA3P can solve this scene within 0.1 s: seen once in a clean-clone run)
            _set_params("ca3p_planner", planner="rrtc", time_limit=0.1, max_nodes=1_000_000)
            _assert_failure(client.call(make_plan_request(goal)), "timeout", "time limit")
            _set_params("ca3p_planner", planner="ca3p", time_limit=30.0, max_nodes=10)
            _assert_failure(client.call(make_plan_request(goal)), "no_path", "node cap")
            _set_params("ca3p_planner", max_nodes=1500)
            client.publishing = False
            time.sleep(1.6)
            values = _assert_failure(client.call(make_plan_request(goal)), "stale_scene", "target")
            client.publishing = True
            time.sleep(0.5)
            # a second request while one is planning is refused at once with "busy", not dropped. The first must
            # still be planning a second later, and a compiled CA3P search can finish in less: it is RRTc, which
            # never pushes and so finds no way through paper_scene0's row of boxes before its 8 s time limit
            _set_params("ca3p_planner", planner="rrtc", time_limit=8.0, max_nodes=1_000_000)
            first = client.client.call_async(make_plan_request(goal))
            time.sleep(1.0)
            resp, (status, values) = client.call(make_plan_request(goal))
            assert len(resp.plan.poses) == 0 and values["code"] == "busy", (values, status.message)
            deadline = time.monotonic() + 60
            while not first.done() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert first.done() and len(first.result().plan.poses) == 0  # RRTc's time limit ended it
            _set_params("ca3p_planner", planner="ca3p", time_limit=30.0, max_nodes=1500)
            time.sleep(0.5)  # let the first request's status arrive before the next call counts statuses
            # the node still answers a good request, and counts requests
            resp, (status, values) = client.call(make_plan_request(goal))
            assert len(resp.plan.poses) > 10 and values["code"] == "ok" and values["request_id"] == 11
        finally:
            client.close()


def test_no_scene_and_fixed_obstacle_goal(ros, tmp_path):
    scene = load_scene("paper_scene1")
    fixed = scene.fixed_obstacles[0]
    with ProcessGroup(log_dir=tmp_path) as group:
        _planner(group, "scene_file:=paper_scene1", "use_file_poses:=false", "scene_topic:=other/scene",
                 "time_limit:=5.0", remaps=("__node:=planner_b", "plan:=plan_b"))
        client = Client(scene, scene_topic="other/scene", service="plan_b")
        try:
            client.publishing = False
            _assert_failure(client.call(make_plan_request(scene.goal.pose)), "no_scene", "never been measured|no scene")
            client.publishing = True
            time.sleep(0.5)
            goal_in_fixed = (fixed.pose[0], fixed.pose[1], 1.5708)
            _assert_failure(client.call(make_plan_request(goal_in_fixed)), "invalid_goal", fixed.name)
        finally:
            client.close()


def _readme_snippet() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- plan-client-snippet -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md lacks the /plan Python client snippet"
    return m.group(1)


def test_readme_python_client_snippet_runs(tmp_path):
    with ProcessGroup(log_dir=tmp_path) as group:
        planner = _planner(group, "scene_file:=paper_scene4", "seed:=2", "time_limit:=30.0")
        script = tmp_path / "snippet.py"
        script.write_text(_readme_snippet())
        out = subprocess.run([sys.executable, str(script)], env=ros_environment(), capture_output=True, text=True,
                             timeout=90)
        assert out.returncode == 0, out.stdout + out.stderr + group.logs()
        assert re.search(r"poses: [1-9]\d+", out.stdout), out.stdout
        # Ctrl-C ends the node and its planning worker: nothing is left for SIGKILL, no traceback
        assert planner.stop() == 0 and not planner.killed, group.logs()
        for noise in ("Traceback", "never retrieved", "leaked", "Exception ignored"):
            assert noise not in planner.log_text(), group.logs()


def test_a_start_touching_a_movable_obstacle_is_valid_but_deep_overlap_or_a_fixed_one_is_not():
    """A replan starts where execution left off, often with the target against an obstacle it pushed."""
    from ca3p_msgs_py.errors import PlanCode, PlanningError
    from ca3p_planner.problem import START_CONTACT_TOLERANCE, make_problem

    half = math.pi / 2
    scene = load_scene("paper_scene0").with_poses({"box_2": (0.25, 0.25, half)})  # parallel to the target
    for overlap in (0.0, 0.001, START_CONTACT_TOLERANCE - 0.0005):  # box_2 spans y 0.215..0.285
        problem = make_problem(scene, (0.25, 0.215 - 0.035 + overlap, half))
        assert problem.start[1] == pytest.approx(0.18 + overlap)
    with pytest.raises(PlanningError) as info:
        make_problem(scene, (0.25, 0.18 + START_CONTACT_TOLERANCE + 0.002, half))
    assert info.value.code is PlanCode.INVALID_START and "box_2" in info.value.message and "mm" in info.value.message
    fixed = load_scene("paper_scene1")  # the hexagon at (0.25, 0.3) is fixed; its lower edge is at y 0.248
    with pytest.raises(PlanningError) as info:  # with no start_overlap_tolerance (test_start_overlap.py: with it)
        make_problem(fixed, (0.25, 0.3 - 0.051962 - 0.035 + 0.001, half), start_overlap_tolerance=0.0)
    assert info.value.code is PlanCode.INVALID_START and "hexagon" in info.value.message


def test_a_start_a_little_out_of_the_workspace_is_planned_in_a_grown_one_and_far_out_is_refused():
    """A tracking error near the edge (the goal is 15 mm from it) can leave the target's corner outside."""
    from ca3p_msgs_py.errors import PlanCode, PlanningError
    from ca3p_planner.planner import plan
    from ca3p_planner.problem import PlannerOptions
    from ca3p_planner.service import grown_workspace

    scene = load_scene("paper_scene0")
    start = (0.3747, 0.442, -2.2612)  # seen in a closed-loop run: a corner 7.2 mm beyond y = 0.5
    with pytest.raises(PlanningError, match="outside the workspace"):
        plan(scene, "ca3p", PlannerOptions(seed=1, time_limit=5.0), start=start)
    grown = grown_workspace(scene, start, 0.02)
    assert grown.workspace_x == scene.workspace_x and grown.workspace_y[0] == scene.workspace_y[0]
    assert grown.workspace_y[1] == pytest.approx(0.5232, abs=2e-4)  # the corner + the rod diameter + 1 mm
    result = plan(grown, "ca3p", PlannerOptions(seed=1, time_limit=30.0), start=start)
    assert result.code is PlanCode.OK and result.plan is not None
    assert grown_workspace(scene, start, 0.005) is scene  # beyond the tolerance: unchanged, so refused
    assert grown_workspace(scene, (0.25, 0.25, 1.5708), 0.02) is scene  # the rod fits all round: unchanged
    assert grown_workspace(scene, scene.target.pose, 0.02) is scene  # 15 mm from the edge: the rod just fits


def test_the_default_start_tolerance_holds_a_target_pushed_22_mm_out():
    """Seen in the closed loop on paper_scene0 (the end-to-end test inside ``make test``): a tracking error in
    the last segment carried the target's corner 21.6 mm beyond y = 0.5, and with a 20 mm tolerance five /plan
    requests were refused (invalid_start) and the run failed. The default now grows the workspace for it."""
    from ca3p_planner.planner import plan
    from ca3p_planner.problem import PlannerOptions
    from ca3p_planner.service import ServiceSettings, grown_workspace

    scene = load_scene("paper_scene0")
    poses = {"target": (0.15949, 0.46007, 2.13208), "box_1": (0.08558, 0.26757, 2.71528),
             "box_2": (0.26528, 0.28773, 0.21768), "box_3": (0.39999, 0.25001, 1.88502)}
    scene = scene.with_poses(poses)
    tolerance = ServiceSettings().start_workspace_tolerance
    assert grown_workspace(scene, poses["target"], 0.02) is scene
    grown = grown_workspace(scene, poses["target"], tolerance)
    assert grown.workspace_y[1] == pytest.approx(0.5216 + 0.016, abs=3e-4)
    result = plan(grown, "ca3p", PlannerOptions(seed=1, time_limit=20.0))
    assert result.plan is not None, result.stats


def test_a_target_pushed_to_the_edge_gets_room_for_the_rod_behind_it():
    """Seen in the closed loop on paper_scene0: the last push left the target 12 mm past the goal, its footprint
    inside the workspace but 3 mm from the edge, where the rod no longer fits behind it; in the strict workspace
    every search timed out with one node. The grown workspace holds the rod behind it: a plan is found."""
    from ca3p_planner.planner import plan
    from ca3p_planner.problem import PlannerOptions
    from ca3p_planner.service import grown_workspace

    scene = load_scene("paper_scene0")
    poses = {"target": (0.24619, 0.46204, 1.60029), "box_1": (0.08231, 0.31932, 1.61792),
             "box_2": (0.25159, 0.25533, 1.09801), "box_3": (0.42180, 0.32168, 0.70671)}
    scene = scene.with_poses(poses)
    strict = plan(scene, "ca3p", PlannerOptions(seed=0, time_limit=3.0))
    assert strict.plan is None and strict.stats["nodes"] == 1
    grown = grown_workspace(scene, poses["target"], 0.02)
    assert grown.workspace_y[1] > scene.workspace_y[1] + 0.01 and grown.workspace_x == scene.workspace_x
    result = plan(grown, "ca3p", PlannerOptions(seed=0, time_limit=30.0))
    assert result.plan is not None, result.stats
    from ca3p_planner.validator import validate_plan
    report = validate_plan(result.plan, grown)
    assert report.ok, report.summary()


def test_each_request_gets_its_own_seed_so_a_retry_is_not_the_same_search():
    """With a fixed seed, request k plans with seed + k - 1: a run replays, a retried request searches anew."""
    from ca3p_planner.service import PlanningService, ServiceSettings, request_seed

    assert [request_seed(5, k) for k in (1, 2, 3)] == [5, 6, 7] and request_seed(None, 4) is None
    scene = load_scene("paper_scene4")

    def two_plans():
        service = PlanningService(scene, ServiceSettings(seed=2, time_limit_s=30.0))
        try:
            out = [service.handle(service.next_request_id(), None, scene.goal.pose, 0.0, 0.0) for _ in range(2)]
        finally:
            service.close()
        assert all(o.result is not None and o.result.plan is not None for o in out), [o.message for o in out]
        return [[s.pose for s in o.result.plan.steps] for o in out]

    first, again = two_plans(), two_plans()
    assert first == again  # reproducible
    assert first[0] != first[1]  # the second request (same start and goal) did not repeat the first search


def test_ctrl_c_while_a_plan_is_being_computed_ends_the_node_cleanly(ros, tmp_path):
    """The worker is ended with the node; the request in flight gets no reply into a destroyed node."""
    scene = load_scene("paper_scene1")
    with ProcessGroup(log_dir=tmp_path) as group:
        planner = _planner(group, "scene_file:=paper_scene1", "seed:=1", "time_limit:=60.0", "max_nodes:=1000000")
        client = Client(scene)
        try:
            assert client.client.wait_for_service(timeout_sec=20.0)
            # a 10 um goal tolerance: the search runs until its 60 s limit, so the request is still in flight
            future = client.client.call_async(make_plan_request(scene.goal.pose, tolerance=1e-5))
            time.sleep(3.0)
            assert not future.done(), "the plan came too fast to test a stop while planning"
            assert planner.stop() == 0 and not planner.killed, group.logs()
        finally:
            client.close()
        for noise in ("Traceback", "never retrieved", "leaked", "Exception ignored", "Destroyable"):
            assert noise not in planner.log_text(), group.logs()


def test_a_search_that_cannot_grow_says_so_at_once_instead_of_waiting_for_the_time_limit():
    """Seen in the closed loop on paper_scene0 (sweep, seed 0): the plan pushed box_2 ahead to beyond the
    workspace edge and the last segment left the target 11 mm past the goal, pinned under box_2: the rod fits
    on no face that moves it, and every push from the root is rejected. Two /plan requests then drew samples for
    their whole 50 s. Now such a search ends at once with NO_PATH ("exhausted"), the service says why, and the
    controller's next request (a new seed) can find one of the few pushes that work."""
    from ca3p_msgs_py.errors import PlanCode
    from ca3p_planner.planner import plan
    from ca3p_planner.problem import PlannerOptions
    from ca3p_planner.service import PlanningService, ServiceSettings, grown_workspace

    scene = load_scene("paper_scene0")
    poses = {"target": (0.24050, 0.46099, 1.58513), "box_1": (0.10000, 0.25000, 1.88514),
             "box_2": (0.22538, 0.53077, 1.58514), "box_3": (0.40000, 0.25000, 1.88494)}
    grown = grown_workspace(scene.with_poses(poses), poses["target"], ServiceSettings().start_workspace_tolerance)
    # under the authors' rule (no face switch in contact; the default allows them, and then this seed finds a plan)
    stuck = plan(grown, "ca3p", PlannerOptions(seed=1, time_limit=20.0, switch_in_contact=False))
    assert stuck.plan is None and stuck.code is PlanCode.NO_PATH
    assert stuck.stats["stop_reason"] == "exhausted" and stuck.stats["planning_time_s"] < 5.0
    assert stuck.stats["nodes"] < 10
    found = plan(grown, "ca3p", PlannerOptions(seed=0, time_limit=20.0, switch_in_contact=False))
    assert found.plan is not None, found.stats
    assert plan(grown, "ca3p", PlannerOptions(seed=1, time_limit=20.0)).plan is not None
    service = PlanningService(scene, ServiceSettings(seed=1, time_limit_s=20.0, switch_in_contact=False))
    try:
        service.update(poses, {name: 0.0 for name in poses})
        out = service.handle(service.next_request_id(), None, tuple(scene.goal.pose), 0.0, 0.0)
    finally:
        service.close()
    assert out.code is PlanCode.NO_PATH and "cannot grow" in out.message
