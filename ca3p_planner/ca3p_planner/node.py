"""``planner_node``: the ``/plan`` service (nav_msgs/srv/GetPlan) and the Nav2 planner action of the CA3P planner.

The node only translates between ROS and :class:`~ca3p_planner.service.PlanningService`:
scene-state MarkerArray in, GetPlan requests in; path in the response, control sequence, plan
markers and path published latched, one status per request on ``/diagnostics``. Answering
``/plan`` never moves anything. Planning runs in a worker process; the service callback has its
own callback group, so scene updates keep arriving while a plan is computed, and a second
request while one runs is answered at once with code ``busy``. The service and the status
publisher keep a burst of requests (``SERVICE_QOS``, ``STATUS_QOS``): each gets its answer and status.
The action ``compute_path_to_pose`` (``nav2_msgs/action/ComputePathToPose``, :mod:`ca3p_msgs_py.codecs.nav2`)
plans the same way: a goal that arrives while a plan runs is rejected at once, a cancel stops the search
(:meth:`~ca3p_planner.service.PlanningService.cancel`); its requests share the counter and the status.
Scene state is decoded against the node's clock (``markers_to_scene(..., now_ns)``): a marker stamped
ahead of it or far from the workspace is refused, and the refusal is named when the body goes stale.
"""

from __future__ import annotations

import sys
import time

from ca3p_msgs_py.codecs.diagnostics import planner_status
from ca3p_msgs_py.codecs.nav2 import compute_path_result, parse_compute_path_goal
from ca3p_msgs_py.codecs.plan_markers import plan_markers
from ca3p_msgs_py.codecs.plan_msgs import plan_to_path, plan_to_trajectory
from ca3p_msgs_py.codecs.plan_request import default_start_hint, parse_plan_request
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.ros.parameters import declare_table
from ca3p_msgs_py.ros.qos import LATCHED_QOS, SERVICE_QOS, STATUS_QOS, qos_for
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.scene_io import load_scene
from diagnostic_msgs.msg import DiagnosticArray
from nav2_msgs.action import ComputePathToPose
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import names

from .parameters import NODE_NAME, TABLE, settings_changes, settings_from
from .service import PlanningService

READY_LOG = "planner_node ready"


class PlannerNode(Node):
    """Serves ``/plan``; see the module docstring."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = declare_table(self, TABLE, apply=self.on_parameters)
        self.template = load_scene(values["scene_file"])
        settings = settings_from(values)
        self.service = PlanningService(self.template, settings)
        warm = self.service.warm_up()
        self._last_plan_id = 0
        self.path_pub = self.create_publisher(Path, names.PLAN_PATH, LATCHED_QOS)
        self.control_pub = self.create_publisher(JointTrajectory, names.PLAN_CONTROL, LATCHED_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, names.PLAN_MARKERS, LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, STATUS_QOS)
        self.create_subscription(MarkerArray, values["scene_topic"], self.on_scene, qos_for(names.SCENE_STATE),
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(GetPlan, names.PLAN_SERVICE, self.on_plan, qos_profile=SERVICE_QOS,
                            callback_group=ReentrantCallbackGroup())
        self.action = ActionServer(self, ComputePathToPose, names.COMPUTE_PATH_TO_POSE_ACTION, self.on_compute_path,
                                   goal_callback=self.on_action_goal, cancel_callback=self.on_action_cancel,
                                   callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"{READY_LOG}: scene {self.template.name}, planner {settings.planner}, "
                               f"time limit {settings.time_limit_s} s; {warm}")

    def on_parameters(self, changed: dict) -> None:
        """Accepted changes (checked against ``TABLE``): the next request plans with them."""
        self.service.with_settings(**settings_changes(changed))
        self.get_logger().info(f"parameters changed: {changed}")

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def on_scene(self, msg: MarkerArray) -> None:
        measured = markers_to_scene(msg, self.template, now_ns=self.now_ns())
        for line in measured.problems:
            self.get_logger().warning(f"scene state: {line}", throttle_duration_sec=5.0)
        if measured.bodies or measured.refused:
            self.service.update(measured.poses(), {n: m.stamp_ns * 1e-9 for n, m in measured.bodies.items()},
                                measured.refused)

    def on_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        request_id = self.service.next_request_id()
        try:
            parsed = parse_plan_request(request)
        except PlanningError as exc:
            self._publish_status(exc.code, exc.message, request_id, None)
            response.plan = _empty_path()
            return response
        _, _, path, _ = self._serve(request_id, parsed.start, parsed.goal, parsed.tolerance, start_msg=request.start)
        response.plan = path if path is not None else _empty_path()
        return response

    def on_action_goal(self, goal_request) -> GoalResponse:
        """Accept a ComputePathToPose goal only when no plan runs (it takes the slot at once)."""
        return GoalResponse.ACCEPT if self.service.reserve() else GoalResponse.REJECT

    def on_action_cancel(self, goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT if self.service.cancel() else CancelResponse.REJECT

    def on_compute_path(self, goal_handle) -> ComputePathToPose.Result:
        request_id = self.service.next_request_id()
        t0 = time.monotonic()
        try:
            parsed = parse_compute_path_goal(goal_handle.request)
            code, message, path, stats = self._serve(request_id, parsed.start, parsed.goal, 0.0, parsed.planner,
                                                     reserved=True)
        except PlanningError as exc:
            self.service.release()
            code, message, path, stats = exc.code, exc.message, None, {}
            self._publish_status(code, message, request_id, None)
        except Exception as exc:  # noqa: BLE001 - a bug ends this goal, never the node
            self.service.release()
            code, message, path, stats = PlanCode.WORKER_DIED, f"internal error: {exc!r}", None, {}
            self.get_logger().error(f"{names.COMPUTE_PATH_TO_POSE_ACTION} goal {request_id}: {message}")
        result = compute_path_result(code, message, path, stats.get("planning_time_s", time.monotonic() - t0))
        if code is PlanCode.OK:
            goal_handle.succeed()
        elif code is PlanCode.CANCELLED and _cancel_requested(goal_handle):
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _serve(self, request_id: int, start, goal, tolerance: float, planner: str | None = None,
               reserved: bool = False, start_msg=None) -> tuple[PlanCode, str, Path | None, dict]:
        """Plan one decoded request, publish the plan (path, control, markers) and the status; ``(code, message,
        path or None, stats)``. ``start_msg``: the GetPlan start, for the default-start hint of a refusal."""
        outcome = self.service.handle(request_id, start, goal, tolerance, self.now_ns() * 1e-9, planner, reserved)
        message = outcome.message + (default_start_hint(outcome.code, start_msg) if start_msg is not None else "")
        if outcome.code is not PlanCode.OK:
            stats = _scalars(outcome.result.stats if outcome.result is not None else None)
            self._publish_status(outcome.code, message, request_id, goal, stats=stats)
            return outcome.code, message, None, stats
        if not self.context.ok():
            return outcome.code, message, None, {}
        the_plan = outcome.result.plan
        the_plan.plan_id = self._last_plan_id = max(self.now_ns(), self._last_plan_id + 1)
        path = plan_to_path(the_plan)
        self.control_pub.publish(plan_to_trajectory(the_plan, outcome.scene))
        self.markers_pub.publish(plan_markers(the_plan, outcome.scene))
        self.path_pub.publish(path)
        stats = _scalars(the_plan.stats)
        self._publish_status(PlanCode.OK, message, request_id, goal, the_plan.plan_id, stats)
        return PlanCode.OK, message, path, stats

    def _publish_status(self, code, message, request_id, goal, plan_id: int = 0, stats=None) -> None:
        if not self.context.ok():  # shutting down (Ctrl-C ended a request in flight): nothing can be published
            return
        text = f"/plan request {request_id}: {PlanCode(code).value}: {message}"
        if code is PlanCode.OK:  # one call site per severity: rclpy refuses to mix them at one site
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        self.diag_pub.publish(planner_status(code, message, request_id, goal, self.now_ns(), plan_id, stats,
                                             self.service.scene_source))

    def destroy_node(self):
        self.action.destroy()
        self.service.close()
        self.service.stop_resource_tracker()  # the node's process ends next: leave no child behind
        super().destroy_node()


#: wall s the goal may take to reach CANCELING after the cancel callback (which stops the search) returns
CANCEL_STATE_WAIT_S = 5.0


def _cancel_requested(goal_handle) -> bool:
    """Wait for the goal to reach CANCELING: rclpy calls the cancel callback first and moves the goal after it
    returns, and the search it stopped may answer before that (a goal must be CANCELING to end CANCELED)."""
    end = time.monotonic() + CANCEL_STATE_WAIT_S
    while not goal_handle.is_cancel_requested and time.monotonic() < end:
        time.sleep(0.005)
    return goal_handle.is_cancel_requested


def _empty_path() -> Path:
    """The failure answer: an empty path in ``world``."""
    path = Path()
    path.header.frame_id = names.WORLD_FRAME
    return path


def _scalars(stats: dict | None) -> dict:
    return {k: v for k, v in (stats or {}).items() if isinstance(v, (int, float, str, bool))}


def main(argv=None) -> int:
    return run_node(PlannerNode, argv, threads=4, doc=__doc__, params=TABLE,
                    usage="planner_node [--ros-args -p scene_file:=NAME -p planner:=ca3p|ca3p-s|rrtc ...]")


if __name__ == "__main__":
    sys.exit(main())
