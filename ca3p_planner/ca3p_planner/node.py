"""``planner_node``: the ``/plan`` service (nav_msgs/srv/GetPlan) of the CA3P planner.

The node only translates between ROS and :class:`~ca3p_planner.service.PlanningService`:
scene-state MarkerArray in, GetPlan requests in; path in the response, control sequence, plan
markers and path published latched, one status per request on ``/diagnostics``. Answering
``/plan`` never moves anything. Planning runs in a worker process; the service callback has its
own callback group, so scene updates keep arriving while a plan is computed, and a second
request while one runs is answered at once with code ``busy``. The service and the status
publisher keep a burst of requests (``SERVICE_QOS``, ``STATUS_QOS``): each gets its answer and status.
Scene state is decoded against the node's clock (``markers_to_scene(..., now_ns)``): a marker stamped
ahead of it or far from the workspace is refused, and the refusal is named when the body goes stale.
"""

from __future__ import annotations

import sys

from ca3p_msgs_py.codecs.diagnostics import planner_status
from ca3p_msgs_py.codecs.plan_markers import plan_markers
from ca3p_msgs_py.codecs.plan_msgs import plan_to_path, plan_to_trajectory
from ca3p_msgs_py.codecs.plan_request import parse_plan_request
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.ros.parameters import declare_table
from ca3p_msgs_py.ros.qos import LATCHED_QOS, SERVICE_QOS, STATUS_QOS, qos_for
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.scene_io import load_scene
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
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
        goal = None
        try:
            parsed = parse_plan_request(request)
            goal = parsed.goal
            outcome = self.service.handle(request_id, parsed.start, parsed.goal, parsed.tolerance, self.now_ns() * 1e-9)
        except PlanningError as exc:
            self._publish_status(exc.code, exc.message, request_id, goal)
            response.plan = Path()
            response.plan.header.frame_id = names.WORLD_FRAME
            return response
        if outcome.code is not PlanCode.OK:
            stats = outcome.result.stats if outcome.result is not None else None
            self._publish_status(outcome.code, outcome.message, request_id, goal, stats=_scalars(stats))
            response.plan = Path()
            response.plan.header.frame_id = names.WORLD_FRAME
            return response
        if not self.context.ok():
            return response
        the_plan = outcome.result.plan
        the_plan.plan_id = self._last_plan_id = max(self.now_ns(), self._last_plan_id + 1)
        path = plan_to_path(the_plan)
        self.control_pub.publish(plan_to_trajectory(the_plan, outcome.scene))
        self.markers_pub.publish(plan_markers(the_plan, outcome.scene))
        self.path_pub.publish(path)
        self._publish_status(PlanCode.OK, outcome.message, request_id, goal, the_plan.plan_id, _scalars(the_plan.stats))
        response.plan = path
        return response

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
        self.service.close()
        self.service.stop_resource_tracker()  # the node's process ends next: leave no child behind
        super().destroy_node()


def _scalars(stats: dict | None) -> dict:
    return {k: v for k, v in (stats or {}).items() if isinstance(v, (int, float, str, bool))}


def main(argv=None) -> int:
    return run_node(PlannerNode, argv, threads=3, doc=__doc__, params=TABLE,
                    usage="planner_node [--ros-args -p scene_file:=NAME -p planner:=ca3p|ca3p-s|rrtc ...]")


if __name__ == "__main__":
    sys.exit(main())
