"""``controller_node``: executes the plan it asked for, switches faces, replans; the pusher command.

A goal on ``goal_pose`` starts a run: the node calls ``/plan`` (start = the target's current pose),
executes only the control sequence whose id matches the answer and whose start is near the current
state, and replans from the current state when tracking fails (:mod:`ca3p_controller.supervisor`).
It publishes the rod tip velocity on ``pusher/cmd_vel`` (TwistStamped, world) at ``control_rate``
of the node's clock (sim time under ``use_sim_time``) and one status per tick on ``/diagnostics``
(``ca3p_controller: execution``); ``/tf`` world -> ``rod_tip``, each rod tip position it takes in (its
stamp; axes parallel to world: the node uses the position only). ``controller/stop`` (Trigger) ends
the run and stops the pusher; ``controller/pause`` (SetBool) holds it (the plan's clock stops with
it). The pusher stops when the rod pose goes stale, or the target's while the rod touches it. Before
each /plan request the rod leaves the camera's line of sight to the target and the node waits for a fresh target pose
(``clear_view``; the camera position from ``tabletop_file``). The push slows down over the plan's last
``arrival_distance`` (to ``arrival_speed``). A run succeeds when the plan is executed and a target pose taken
with the rod stopped is within the scene's ``goal.execution_tolerance`` of the goal; within ``near_goal_radius``
of it the node asks /plan for a short correcting plan with a tight tolerance (at most ``max_corrections``, each
closer, else the run ends ``goal_not_reached``); farther out it replans (bounded by ``max_replans``); a 1-step
plan (the goal already met) is success with nothing executed. A control sequence is checked before it runs
(:func:`~ca3p_controller.plan_check.check_control_sequence`).
Every subscription, service, timer and /plan answer callback turns an exception into a refusal with the
reason, logged and in the status: the node outlives any input. Parameters: ``controller_node --help``
(:mod:`ca3p_controller.parameters`); ``config/controller.yaml`` holds the bringup's overrides.
"""

from __future__ import annotations

import functools
import sys
import time

import numpy as np
from ca3p_msgs_py.codecs.diagnostics import ERROR, OK, WARN, diagnostic_array, make_status
from ca3p_msgs_py.codecs.plan_msgs import trajectory_to_plan
from ca3p_msgs_py.codecs.plan_request import make_plan_request, twist_command
from ca3p_msgs_py.codecs.pose import planar_from_pose_stamped
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
from ca3p_msgs_py.codecs.tf import transform_stamped
from ca3p_msgs_py.codecs.time import time_to_ns
from ca3p_msgs_py.errors import CodecError, SceneError
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.ros.parameters import declare_table
from ca3p_msgs_py.ros.qos import LATCHED_QOS, qos_for
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.ros.tf import TfPublisher
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import load_tabletop
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.srv import GetPlan
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import mechanics_kernels, names

from .parameters import NODE_NAME, TABLE, supervisor_config
from .supervisor import Frame, RunState, RunSupervisor, SupervisorConfig

STATUS_NAME = "ca3p_controller: execution"
READY_LOG = "controller_node ready"
MAX_KEPT_CONTROLS = 8  #: control sequences kept while waiting for the one a /plan answer names


class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        t0 = time.perf_counter()
        mechanics_kernels.warm_up()  # the model's kernels compile (or load from numba's cache) now, not in a tick
        warm_s = time.perf_counter() - t0
        values = declare_table(self, TABLE, apply=self.on_parameters)
        self.scene = load_scene(values["scene_file"])
        self.period = 1.0 / float(values["control_rate"])
        camera = load_tabletop(values["tabletop_file"] or None).camera.position
        body = PushedBody.target_of(self.scene)
        clear_height = max(b.height for b in self.scene.bodies)  # the rod moves over the tallest body
        self.params = values
        self.supervisor = RunSupervisor(body, clear_height, supervisor_config(values, SupervisorConfig(
            camera_position=tuple(float(v) for v in camera), marker_height=float(self.scene.target.height),
            workspace=(tuple(self.scene.workspace_x), tuple(self.scene.workspace_y)),
            goal_tolerance=(self.scene.goal.execution_tolerance.position, self.scene.goal.execution_tolerance.angle))))
        self.rod: np.ndarray | None = None
        self.rod_stamp: float | None = None
        self.target_pose = None
        self.target_stamp: float | None = None
        self.frames: list[Frame] = []
        self.obstacles: dict = {}
        self.controls: dict[int, JointTrajectory] = {}  # the latest few control sequences by plan id
        self.missed = 0
        self._reported = (RunState.IDLE, 0, 0)  # (state, replans, plan failures) last logged
        self.cmd_pub = self.create_publisher(TwistStamped, names.PUSHER_COMMAND, qos_for(names.PUSHER_COMMAND))
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos_for(names.DIAGNOSTICS))
        self.tf = TfPublisher(self)
        # every callback is guarded: an exception ends in a refusal with its reason (logged, in the status)
        guard = self._guarded
        self.create_subscription(PoseStamped, names.GOAL_POSE, guard("goal", self.on_goal, self._goal_failed),
                                 qos_for(names.GOAL_POSE))
        self.create_subscription(JointTrajectory, names.PLAN_CONTROL,
                                 guard("control sequence", self.on_control, self._control_failed), LATCHED_QOS)
        self.create_subscription(MarkerArray, values["scene_topic"],
                                 guard("scene message", self.on_scene, self._ignored), qos_for(names.SCENE_STATE))
        self.create_subscription(PoseStamped, values["rod_topic"], guard("rod tip pose", self.on_rod, self._ignored),
                                 qos_for(names.ROD_TIP_POSE))
        self.plan_client = self.create_client(GetPlan, names.PLAN_SERVICE)
        self.create_service(Trigger, names.CONTROLLER_STOP, guard("stop", self.on_stop, self._service_failed))
        self.create_service(SetBool, names.CONTROLLER_PAUSE, guard("pause", self.on_pause, self._service_failed))
        self.create_timer(self.period, guard("control tick", self.on_tick, self._tick_failed, throttle=True))
        self.get_logger().info(f"{READY_LOG}: scene {self.scene.name}, {1 / self.period:.0f} Hz "
                               f"(model kernels warm in {warm_s:.2f} s)")

    def on_parameters(self, changed: dict) -> None:
        """Accepted changes (checked against ``TABLE``): the supervisor's limits at once, execution from the
        next plan on."""
        self.params = {**self.params, **changed}
        self.supervisor.cfg = supervisor_config(self.params, self.supervisor.cfg)
        self.get_logger().info(f"parameters changed: {changed}")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- callback guards ------------------------------------------------------------------------
    def _guarded(self, what: str, callback, on_error, throttle: bool = False):
        """``callback`` wrapped: an exception in it is logged with ``what`` (at most once a second when
        ``throttle``) and handed to ``on_error(what, exc, *args)``, whose value the wrapper returns (a
        service's response); it never reaches the executor, so the node stays up."""
        @functools.wraps(callback)
        def run(*args):
            try:
                return callback(*args)
            except Exception as exc:  # noqa: BLE001 - the node outlives any input: refuse it, with the reason
                text = f"{what} failed with an internal error: {exc!r}"
                if throttle:  # two call sites: an rclpy logger call site keeps one throttle
                    self.get_logger().error(text, throttle_duration_sec=1.0)
                else:
                    self.get_logger().error(text)
                try:
                    return on_error(what, exc, *args)
                except Exception as exc2:  # noqa: BLE001 - the refusal itself failed: say so, stay up
                    self.get_logger().error(f"{what}: handling {exc!r} failed too: {exc2!r}")
                    return args[1] if len(args) == 2 else None  # a service's (request, response): the response
        return run

    def _halt(self) -> None:
        """Send a zero command now (the rod stops while the fault is handled)."""
        self.cmd_pub.publish(twist_command((0.0, 0.0, 0.0), self.get_clock().now().nanoseconds))

    def _goal_failed(self, what: str, exc: Exception, msg) -> None:
        self.supervisor.refuse_goal(f"internal error {exc!r}")

    def _control_failed(self, what: str, exc: Exception, msg) -> None:
        try:
            plan_id = time_to_ns(msg.header.stamp)
        except Exception:  # noqa: BLE001 - no id to refuse: the run's wait for its sequence times out
            return
        self.controls.pop(plan_id, None)
        self.supervisor.refuse_control_sequence(plan_id, f"internal error {exc!r}")

    def _ignored(self, what: str, exc: Exception, msg) -> None:
        """A measurement that cannot be read is dropped (the staleness checks stop the pusher if none come)."""

    def _service_failed(self, what: str, exc: Exception, request, response):
        self._halt()
        self.supervisor.abort(f"internal error in {what}: {exc!r}")
        response.success, response.message = False, f"{what} failed: {exc!r}; run aborted, pusher halted"
        return response

    def _tick_failed(self, what: str, exc: Exception) -> None:
        self._halt()  # a bug must not leave the rod moving: stop, fail the run, report
        self.supervisor.abort(f"internal error in the {what}: {exc!r}")

    # -- inputs ---------------------------------------------------------------------------------
    def on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = planar_from_pose_stamped(msg, field="goal")
            if goal is None:
                raise CodecError("goal.pose.orientation", "the zero quaternion is not a goal")
            if not self.scene.in_workspace(np.array([goal[:2]], float))[0]:
                raise ValueError(f"goal position {np.round(goal[:2], 4).tolist()} m is outside the workspace "
                                 f"x {list(self.scene.workspace_x)}, y {list(self.scene.workspace_y)}")
            self.supervisor.set_goal(goal, self.now_s())
        except (CodecError, ValueError) as exc:
            self.get_logger().error(f"goal refused: {exc}")
            self.supervisor.refuse_goal(str(exc))
            return
        self.get_logger().info(f"goal {np.round(goal, 4).tolist()}: asking /plan")

    def on_control(self, msg: JointTrajectory) -> None:
        plan_id = time_to_ns(msg.header.stamp)
        sup = self.supervisor
        if sup.state not in (RunState.PLANNING, RunState.WAITING_PLAN) and plan_id != sup.expected_plan_id:
            self.get_logger().info(f"control sequence {plan_id} ignored: not a plan this controller asked for")
        self.controls[plan_id] = msg  # a foreign sequence must not push the asked-for one out
        while len(self.controls) > MAX_KEPT_CONTROLS:
            self.controls.pop(next(iter(self.controls)))
        self._try_execute()

    def on_scene(self, msg: MarkerArray) -> None:
        try:
            measured = markers_to_scene(msg, self.scene, now_ns=self.get_clock().now().nanoseconds)
        except (CodecError, SceneError, ValueError) as exc:
            self.get_logger().warning(f"scene message ignored: {exc}", throttle_duration_sec=2.0)
            return
        for line in measured.problems:
            self.get_logger().warning(f"scene state: {line}", throttle_duration_sec=5.0)
        target = measured.bodies.get(self.scene.target.name)
        if target is not None:
            stamp = target.stamp_ns * 1e-9
            if self.target_stamp is None or stamp > self.target_stamp:
                self.target_pose, self.target_stamp = target.pose, stamp
                self.frames.append(Frame(stamp, target.pose))
        self.obstacles.update({n: m.pose for n, m in measured.bodies.items() if n != self.scene.target.name})

    def on_rod(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        rod = np.array([p.x, p.y, p.z], float)
        if not np.all(np.isfinite(rod)):
            self.get_logger().warning(f"rod tip pose ignored: not finite {rod.tolist()}", throttle_duration_sec=2.0)
            return
        self.rod, self.rod_stamp = rod, time_to_ns(msg.header.stamp) * 1e-9
        self.tf.send([transform_stamped(names.ROD_TIP_FRAME, time_to_ns(msg.header.stamp), rod)])

    def on_stop(self, request, response):
        self._halt()
        self.supervisor.stop("controller/stop called")
        response.success, response.message = True, "run stopped, pusher halted"
        return response

    def on_pause(self, request, response):
        self.supervisor.set_paused(bool(request.data), self.now_s())
        if request.data:
            self._halt()
        response.success, response.message = True, "paused" if request.data else "resumed"
        return response

    # -- plan requests --------------------------------------------------------------------------
    def _request_plan(self, request_id: int, tolerance: float = 0.0) -> None:
        if not self.plan_client.service_is_ready():
            self.supervisor.on_plan_answer(None, self.now_s(), "the /plan service is not available", request_id)
            return
        future = self.plan_client.call_async(make_plan_request(self.supervisor.goal, tolerance=tolerance))
        answered = self._guarded("/plan answer", self._on_plan_answer, self._answer_failed)
        future.add_done_callback(lambda f: answered(f, request_id))
        self.get_logger().info(f"/plan request {request_id} sent")

    def _on_plan_answer(self, future, request_id: int) -> None:
        try:
            path = future.result().plan
            plan_id = time_to_ns(path.header.stamp) if path.poses else None
        except Exception as exc:  # noqa: BLE001 - a failed call is a failed answer, reported
            self.supervisor.on_plan_answer(None, self.now_s(), f"/plan call failed: {exc}", request_id)
            return
        self.get_logger().info(f"/plan request {request_id} answered: plan id {plan_id}")
        self.supervisor.on_plan_answer(plan_id, self.now_s(), "empty path (see the planner's status)", request_id)
        self._try_execute()

    def _answer_failed(self, what: str, exc: Exception, future, request_id: int) -> None:
        self.supervisor.on_plan_answer(None, self.now_s(), f"internal error handling the {what}: {exc!r}", request_id)

    def _try_execute(self) -> None:
        """Decode and hand over the control sequence of the plan asked for, once it and the measurements are in.
        A sequence that cannot be used is refused with the reason (logged, in the status) and a new plan asked for."""
        sup = self.supervisor
        plan_id = sup.expected_plan_id
        if sup.state is not RunState.WAITING_PLAN or plan_id not in self.controls:
            return
        if self.target_pose is None or self.rod is None:
            return  # retried from the tick until measurements arrive (or the wait times out)
        try:
            plan = trajectory_to_plan(self.controls[plan_id], scene=self.scene.name)
            accepted = sup.on_control_sequence(plan, self.now_s(), self.target_pose, self.rod)
        except CodecError as exc:
            self.controls.pop(plan_id, None)
            sup.refuse_control_sequence(plan_id, str(exc))
            accepted = False
        except Exception as exc:  # noqa: BLE001 - whatever the sequence did to the core: refuse it, stay up
            self.controls.pop(plan_id, None)
            sup.refuse_control_sequence(plan_id, f"internal error {exc!r}")
            accepted = False
        if accepted:
            self.get_logger().info(sup.message)
        elif sup.state is not RunState.WAITING_PLAN:
            self.get_logger().error(f"control sequence {plan_id} refused: {sup.message}")

    # -- the control tick -----------------------------------------------------------------------
    def on_tick(self) -> None:
        t = self.now_s()
        if self.supervisor.state is RunState.WAITING_PLAN:
            self._try_execute()
        if self.rod is None:
            return
        frames, self.frames = self.frames, []
        tick = self.supervisor.tick(t, self.rod, frames, self.obstacles, self.target_stamp, self.rod_stamp)
        if tick.request_plan:
            self._request_plan(tick.request_id, tick.tolerance)
        self.cmd_pub.publish(twist_command(tuple(float(v) for v in tick.velocity),
                                           self.get_clock().now().nanoseconds))
        if tick.command is not None and tick.command.missed_deadline:
            self.missed += 1
        self._log_transition()
        self._publish_status(tick)

    def _log_transition(self) -> None:
        """Log the supervisor's message when the run state changes or a replan or failed request happens."""
        sup = self.supervisor
        now = (sup.state, sup.replans, sup.plan_failures)
        if now == self._reported:
            return
        bad = sup.state in (RunState.FAILED, RunState.STOPPED) or now[1:] != self._reported[1:]
        self._reported = now
        if bad:  # two call sites: an rclpy logger call site keeps one severity
            self.get_logger().warning(f"{sup.state}: {sup.message}")
        else:
            self.get_logger().info(f"{sup.state}: {sup.message}")

    def _publish_status(self, tick) -> None:
        sup, cmd = self.supervisor, tick.command
        level = ERROR if sup.state is RunState.FAILED else (WARN if sup.replans else OK)
        values = {"phase": sup.phase, "state": str(sup.state), "result": sup.result,
                  "segment": cmd.segment if cmd else 0, "replans": sup.replans,
                  "corrections": sup.corrections,
                  "face_switches": sup.face_switches, "plan_id": sup.expected_plan_id or 0,
                  "tracking_error_m": float(cmd.position_error) if cmd else 0.0,
                  "tracking_error_rad": float(cmd.angle_error) if cmd else 0.0,
                  "solve_time_s": float(cmd.solve_time) if cmd else 0.0, "missed_deadlines": self.missed,
                  "mpc_mode": cmd.mode if cmd else "", "target_age_s":
                      (self.now_s() - self.target_stamp) if self.target_stamp is not None else float("nan")}
        self.diag_pub.publish(diagnostic_array([make_status(STATUS_NAME, level, sup.message, values)],
                                               self.get_clock().now().nanoseconds))


def _stop_pusher(node: ControllerNode) -> None:
    """Send a last zero command, if the context still allows it: after Ctrl-C / SIGTERM rclpy has already
    shut the context down, nothing can be published and the sim's command watchdog stops the arm."""
    if node.context.ok():
        node.cmd_pub.publish(twist_command((0.0, 0.0, 0.0), node.get_clock().now().nanoseconds))


def main(argv=None) -> int:
    return run_node(ControllerNode, argv, doc=__doc__, on_exit=_stop_pusher, params=TABLE,
                    usage="controller_node [--ros-args -p scene_file:=NAME -p control_rate:=25.0 ...]")


if __name__ == "__main__":
    sys.exit(main())
