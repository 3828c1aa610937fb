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
from ca3p_msgs_py.ros.qos import LATCHED_QOS, SERVICE_QOS, STATUS_QOS, qos_for
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.scene_io import DEFAULT_SCENE, load_scene
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import names

from .problem import PLANNERS
from .service import PlanningService, ServiceSettings

READY_LOG = "planner_node ready"


def _float(lo: float, hi: float, text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)])


def _int(lo: int, hi: int, text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])


class PlannerNode(Node):
    """Serves ``/plan``; see the module docstring."""

    def __init__(self):
        super().__init__("ca3p_planner")
        p = self.declare_parameter
        p("scene_file", DEFAULT_SCENE, ParameterDescriptor(
            description="scene geometry: a shipped scene name (paper_scene0..4, ur5_tabletop) or a ca3p-scene/1 path"))
        p("planner", "ca3p", ParameterDescriptor(description=f"planner variant: {', '.join(PLANNERS)}"))
        p("time_limit", 50.0, _float(0.1, 3600.0, "planning time limit, wall-clock seconds"))
        p("max_nodes", 1500, _int(10, 1_000_000, "tree node cap per plan"))
        p("switch_penalty", ServiceSettings.switch_penalty,
          _float(0.0, 1.0, "CA3P: a face switch must bring the nearest reachable point this much closer to the "
                           "sample than staying, m (the paper: 0)"))
        p("switch_in_contact", ServiceSettings.switch_in_contact, ParameterDescriptor(
            description="CA3P: the pusher may switch faces while the target touches an obstacle, where the rod fits "
                        "(false: the authors' rule)"))
        p("seed", -1, _int(-1, 2**31 - 1, "random seed of the planner (request k uses seed + k - 1); "
                                          "-1 = a fresh seed per request"))
        p("position_tolerance", 0.0, _float(0.0, 1.0, "default goal position tolerance, m (0 = the scene's); "
                                                       "a request's tolerance > 0 overrides it"))
        p("angle_tolerance", 0.0, _float(0.0, 3.14, "goal angle tolerance, rad (0 = the scene's)"))
        p("use_file_poses", True, ParameterDescriptor(
            description="until the first scene message, plan with the scene file's poses"))
        p("target_stale_s", 1.0, _float(0.0, 3600.0, "the target's last measurement may be at most this old, s"))
        p("obstacle_stale_s", 60.0, _float(0.0, 1e6, "an obstacle's last measurement may be at most this old, s"))
        p("start_workspace_tolerance", 0.05, _float(0.0, 0.1, "a start footprint at most this far out of the "
                                                            "workspace is planned in a workspace grown to hold "
                                                            "it and the rod behind it (0 = refused), m"))
        p("scene_topic", names.SCENE_STATE, ParameterDescriptor(description="scene-state MarkerArray topic"))
        g = self.get_parameter
        self.template = load_scene(g("scene_file").value)
        seed = int(g("seed").value)
        settings = ServiceSettings(
            planner=str(g("planner").value), time_limit_s=float(g("time_limit").value),
            max_nodes=int(g("max_nodes").value), seed=None if seed < 0 else seed,
            switch_penalty=float(g("switch_penalty").value), switch_in_contact=bool(g("switch_in_contact").value),
            position_tolerance=float(g("position_tolerance").value), angle_tolerance=float(g("angle_tolerance").value),
            use_file_poses=bool(g("use_file_poses").value), target_stale_s=float(g("target_stale_s").value),
            obstacle_stale_s=float(g("obstacle_stale_s").value),
            start_workspace_tolerance=float(g("start_workspace_tolerance").value))
        self.service = PlanningService(self.template, settings)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.service.warm_up()
        self._last_plan_id = 0
        self.path_pub = self.create_publisher(Path, names.PLAN_PATH, LATCHED_QOS)
        self.control_pub = self.create_publisher(JointTrajectory, names.PLAN_CONTROL, LATCHED_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, names.PLAN_MARKERS, LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, STATUS_QOS)
        self.create_subscription(MarkerArray, g("scene_topic").value, self.on_scene, qos_for(names.SCENE_STATE),
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(GetPlan, names.PLAN_SERVICE, self.on_plan, qos_profile=SERVICE_QOS,
                            callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"{READY_LOG}: scene {self.template.name}, planner {settings.planner}, "
                               f"time limit {settings.time_limit_s} s")

    _SETTINGS = {"planner": "planner", "time_limit": "time_limit_s", "max_nodes": "max_nodes", "seed": "seed",
                 "switch_penalty": "switch_penalty", "switch_in_contact": "switch_in_contact",
                 "position_tolerance": "position_tolerance", "angle_tolerance": "angle_tolerance",
                 "use_file_poses": "use_file_poses", "target_stale_s": "target_stale_s",
                 "obstacle_stale_s": "obstacle_stale_s", "start_workspace_tolerance": "start_workspace_tolerance"}

    def on_set_parameters(self, params) -> SetParametersResult:
        """Planner settings change at run time (the next request uses them); the scene file does not."""
        changes = {}
        for prm in params:
            if prm.name in ("scene_file", "scene_topic"):
                return SetParametersResult(successful=False, reason=f"{prm.name} is read at start-up only")
            if prm.name in self._SETTINGS:
                value = prm.value
                if prm.name == "seed":
                    value = None if int(value) < 0 else int(value)
                changes[self._SETTINGS[prm.name]] = value
        try:
            self.service.with_settings(**changes)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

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
    return run_node(PlannerNode, argv, threads=3, doc=__doc__,
                    usage="planner_node [--ros-args -p scene_file:=NAME -p planner:=ca3p|ca3p-s|rrtc ...]")


if __name__ == "__main__":
    sys.exit(main())
