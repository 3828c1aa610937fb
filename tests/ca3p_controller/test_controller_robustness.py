"""The controller node outlives bad input: every callback ends a fault in a refusal with a reason and a status.

Over DDS (sim, controller and, where named, the planner each in their own process, the test's node in a
thread): a goal the target already meets gets the planner's 1-step plan and ends in success with nothing
executed; control sequences with no point, one point, face 99, a negative or decreasing ``time_from_start``
or ``f_n = 1e300`` are refused one after the other, each with its field named in the status, and the
next, good, sequence is executed. In-process: every subscription, service and timer callback survives
an exception.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ca3p_msgs_py.testing import wait_until

rclpy = pytest.importorskip("rclpy")  # noqa: F841

from ca3p_msgs_py.codecs.diagnostics import find_status, values_from_status  # noqa: E402
from ca3p_msgs_py.codecs.plan_msgs import plan_to_path, plan_to_trajectory  # noqa: E402
from ca3p_msgs_py.codecs.plan_request import velocity_from_twist  # noqa: E402
from ca3p_msgs_py.codecs.pose import pose_stamped  # noqa: E402
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene  # noqa: E402
from ca3p_msgs_py.codecs.time import s_to_duration, time_to_ns  # noqa: E402
from ca3p_msgs_py.ros.qos import LATCHED_QOS, qos_for  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402

from ca3p_msgs_py import names  # noqa: E402

pytestmark = pytest.mark.ros

SCENE = "paper_scene4"
STATUS = "ca3p_controller: execution"
PARAMS = Path(__file__).resolve().parents[2] / "ca3p_controller" / "config" / "controller.yaml"
SIM_ARGS = ["-p", f"scene_file:={SCENE}", "-p", "renderer:=tiny", "-p", "camera_rate:=0.0", "-p", "markers_rate:=0.0",
            "-p", "real_time_factor:=1.0", "-p", "lockstep:=true", "-p", "lockstep_period:=0.04",
            "-p", "lockstep_wait:=0.1"]
TRUTH = f"scene_topic:={names.SCENE_GROUND_TRUTH}"
FIRST_ID = 4_343_000_000_000  #: plan ids the test's /plan service hands out: FIRST_ID + request number


def _bad(msg, kind: str):
    """The control sequence ``msg`` broken one way (in place)."""
    if kind == "no points":
        msg.points = []
    elif kind == "one point":
        msg.points = msg.points[:1]
    elif kind == "face 99":
        row = list(msg.points[3].positions)
        row[3] = 99.0
        msg.points[3].positions = row
    elif kind == "negative time":
        for p in msg.points:
            p.time_from_start = s_to_duration(time_to_ns(p.time_from_start) * 1e-9 - 0.1)
    elif kind == "decreasing time":
        msg.points[3].time_from_start = msg.points[1].time_from_start
    elif kind == "huge force":
        row = list(msg.points[2].positions)
        row[7] = 1e300
        msg.points[2].positions = row
    return msg


#: (what is wrong, what the refusal must name), in the order the test's /plan service answers with them
BAD = [("no points", "no points"), ("one point", "from the goal"), ("face 99", "points[3].face = 99"),
       ("negative time", "points[0].time_from_start = -0.1"), ("decreasing time", "points[3].time_from_start"),
       ("huge force", "points[2].f_n = 1e+300")]


class Probe:
    """The test's node (own context, spun in a thread): the controller's status and commands, the sim's target
    pose, the planner's paths; optionally a ``/plan`` service that answers request k with ``answers[k]``."""

    def __init__(self, scene, serve_plan: bool = False):
        from ca3p_msgs_py.ros.spin import SpinThread
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Path as PathMsg
        from nav_msgs.srv import GetPlan
        from rclpy.executors import SingleThreadedExecutor
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory
        from visualization_msgs.msg import MarkerArray

        self.scene = scene
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = n = rclpy.create_node("controller_robustness_probe", context=self.context)
        self.status: list[tuple[str, dict]] = []  # (message, values)
        self.cmds: list[np.ndarray] = []
        self.target: list[tuple] = []
        self.paths: list[int] = []  # number of poses of every plan/path
        self.requests = 0
        self.answers: list = []  # callables: request number, target pose -> (Path, JointTrajectory)
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos_for(names.DIAGNOSTICS))
        n.create_subscription(TwistStamped, names.PUSHER_COMMAND,
                              lambda m: self.cmds.append(np.asarray(velocity_from_twist(m)[0], float)),
                              qos_for(names.PUSHER_COMMAND))
        n.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, self._on_truth, qos_for(names.SCENE_GROUND_TRUTH))
        n.create_subscription(PathMsg, names.PLAN_PATH, lambda m: self.paths.append(len(m.poses)), LATCHED_QOS)
        self.goal_pub = n.create_publisher(PoseStamped, names.GOAL_POSE, qos_for(names.GOAL_POSE))
        self.control_pub = n.create_publisher(JointTrajectory, names.PLAN_CONTROL, LATCHED_QOS)
        self.stop_client = n.create_client(Trigger, names.CONTROLLER_STOP)
        if serve_plan:
            n.create_service(GetPlan, names.PLAN_SERVICE, self._on_plan)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.spin = SpinThread(self.executor)

    def _on_diag(self, msg):
        st = find_status(msg, STATUS)
        if st is not None:
            self.status.append((st.message, values_from_status(st)))

    def _on_truth(self, msg):
        body = markers_to_scene(msg, self.scene).bodies.get(self.scene.target.name)
        if body is not None:
            self.target.append(tuple(body.pose))

    def _on_plan(self, request, response):
        k, self.requests = self.requests, self.requests + 1
        path, control = self.answers[min(k, len(self.answers) - 1)](k, self.target[-1])
        self.control_pub.publish(control)  # the sequence first: the controller keeps it until the answer names it
        response.plan = path
        return response

    def last(self) -> dict:
        return self.status[-1][1] if self.status else {}

    def messages(self) -> list[str]:
        return [m for m, _ in self.status]

    def stop(self):
        from std_srvs.srv import Trigger

        assert self.stop_client.wait_for_service(timeout_sec=15.0), "controller/stop did not appear"
        future = self.stop_client.call_async(Trigger.Request())
        wait_until(future.done, 15.0, "the answer of controller/stop")
        return future.result()

    def close(self):
        self.spin.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _push_plan(body, pose, plan_id: int):
    """A straight 5 cm push of the target from ``pose`` on face 2 (towards +y at the scene's start), the model's
    own rollout."""
    from ca3p_controller.retime import plan_from_inputs

    return plan_from_inputs(body, pose, 2, 0.0, np.tile([0.05, 0.0, 0.0], (20, 1)), plan_id=plan_id,
                            scene=SCENE)


def test_malformed_control_sequences_are_refused_with_the_field_named_and_the_next_good_one_runs(processes):
    from ca3p_controller.node import READY_LOG
    from ca3p_msgs_py.mechanics import PushedBody

    scene = load_scene(SCENE)
    body = PushedBody.target_of(scene)
    processes.start("ca3p-sim-node", name="sim", ros_args=SIM_ARGS)
    controller = processes.start("ca3p-controller-node", name="controller", ros_args=[
        "--params-file", str(PARAMS), "-p", f"scene_file:={SCENE}", "-p", "use_sim_time:=true", "-p", TRUTH,
        "-p", "clear_view:=false", "-p", "max_plan_failures:=20"])
    logs = processes.logs
    assert processes.wait_for_log(controller, READY_LOG, 60.0), logs()
    probe = Probe(scene, serve_plan=True)

    def answer(kind):
        def make(k, pose):
            plan = _push_plan(body, pose, FIRST_ID + k)
            control = plan_to_trajectory(plan)  # no obstacle columns: the plan predicts none
            return plan_to_path(plan), (control if kind is None else _bad(control, kind))
        return make
    probe.answers = [answer(kind) for kind, _ in BAD] + [answer(None)]
    try:
        wait_until(lambda: probe.status and probe.target, 30.0, "controller status and sim state", logs)
        wait_until(lambda: probe.goal_pub.get_subscription_count() > 0
                   and probe.node.count_clients(names.PLAN_SERVICE) > 0,
                   20.0, "the controller's goal subscription and /plan client")
        start = probe.target[-1]
        probe.goal_pub.publish(pose_stamped((start[0], start[1] + 0.05, start[2]), 0))
        good = FIRST_ID + len(BAD)
        wait_until(lambda: probe.last().get("state") == "executing" and probe.last().get("plan_id") == good, 90.0,
                   "the controller executing the good plan after the bad ones", logs)
        messages = probe.messages()
        for kind, text in BAD:
            refused = [m for m in messages if "plan rejected" in m and text in m]
            assert refused, f"no status refused the {kind!r} sequence naming {text!r}: {sorted(set(messages))}"
        log = controller.log_text()
        assert log.count("refused") >= len(BAD) and "Traceback" not in log, log[-6000:]
        executed = {v["plan_id"] for _, v in probe.status if v["state"] == "executing"}
        assert executed == {good}, executed  # none of the bad ones ran
        assert probe.last()["replans"] == len(BAD)
        n_cmds = len(probe.cmds)
        wait_until(lambda: any(np.linalg.norm(v) > 0.01 for v in probe.cmds[n_cmds:]), 20.0, "the rod moving", logs)
        assert probe.stop().success
        wait_until(lambda: probe.last().get("state") == "stopped", 20.0, "the stopped state", logs)
        assert controller.poll() is None, logs()
        free = max(float(np.linalg.norm(v)) for v in probe.cmds)
        assert free <= 0.1 + 1e-9, f"a command of {free} m/s, above free_speed"
    except AssertionError:
        print(logs()[-12000:])
        raise
    finally:
        probe.close()


def test_a_goal_the_target_already_meets_ends_in_success_with_nothing_executed(processes):
    from ca3p_controller.node import READY_LOG
    from ca3p_planner.node import READY_LOG as PLANNER_READY

    scene = load_scene(SCENE)
    processes.start("ca3p-sim-node", name="sim", ros_args=SIM_ARGS)
    planner = processes.start("ca3p-planner-node", name="planner", ros_args=[
        "-p", f"scene_file:={SCENE}", "-p", "use_sim_time:=true", "-p", TRUTH, "-p", "seed:=0",
        "-p", "time_limit:=20.0"])
    controller = processes.start("ca3p-controller-node", name="controller", ros_args=[
        "--params-file", str(PARAMS), "-p", f"scene_file:={SCENE}", "-p", "use_sim_time:=true", "-p", TRUTH])
    logs = processes.logs
    assert processes.wait_for_log(controller, READY_LOG, 60.0), logs()
    assert processes.wait_for_log(planner, PLANNER_READY, 90.0), logs()
    probe = Probe(scene)
    try:
        wait_until(lambda: probe.status and probe.target, 30.0, "controller status and sim state", logs)
        wait_until(lambda: probe.goal_pub.get_subscription_count() > 0, 20.0, "the controller's goal subscription")
        here = probe.target[-1]
        probe.goal_pub.publish(pose_stamped((here[0] + 0.001, here[1], here[2]), 0))  # 1 mm away
        wait_until(lambda: probe.last().get("state") in ("succeeded", "failed", "stopped"), 90.0, "the end of the run",
                   logs)
        end = probe.status[-1]
        assert end[1]["state"] == "succeeded" and end[1]["result"] == "success", end
        assert "already at the goal" in end[0], end
        # the planner's answer, a 1-step plan, comes on its own latched topic from another process: it may
        # reach the probe after the controller's status does
        wait_until(lambda: 1 in probe.paths, 20.0, "the planner's 1-step plan/path", logs)
        assert not any(v["state"] == "executing" for _, v in probe.status)
        assert controller.poll() is None and planner.poll() is None, logs()
        n = len(probe.status)
        wait_until(lambda: len(probe.status) > n + 10, 20.0, "the controller's status going on", logs)
        assert probe.last()["state"] == "succeeded"
    except AssertionError:
        print(logs()[-12000:])
        raise
    finally:
        probe.close()


def test_every_callback_of_the_node_turns_an_exception_into_a_refusal():
    """Garbage into every subscription and service, a fault in the control tick: the node stays up, says why."""
    from ca3p_controller.node import ControllerNode
    from ca3p_controller.supervisor import RunState

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = ControllerNode(context=context, parameter_overrides=[
            rclpy.parameter.Parameter("scene_file", value=SCENE)])
        errors = []
        node.get_logger().error = lambda text, **kw: errors.append(text)
        for sub in node.subscriptions:
            n = len(errors)
            sub.callback(None)  # a message that is not one
            assert len(errors) == n + 1 and "internal error" in errors[-1], (sub.topic_name, errors[n:])
        assert "goal refused" in node.supervisor.message
        (pause,) = [s for s in node.services if s.srv_name.lstrip("/") == names.CONTROLLER_PAUSE]
        response = pause.callback(None, pause.srv_type.Response())  # a request that is not one
        assert response.success is False and "pause failed" in response.message, response
        node.on_goal(pose_stamped((0.15, 0.10, 1.570796)))
        node.rod, node.rod_stamp = np.array([0.1, 0.1, 0.1]), node.now_s()
        assert node.supervisor.state is RunState.CLEARING

        def broken(*args, **kwargs):
            raise RuntimeError("a bug in the core")
        node.supervisor.tick = broken
        (timer,) = list(node.timers)
        timer.callback()
        assert node.supervisor.state is RunState.FAILED and node.supervisor.result == "internal_error"
        assert "a bug in the core" in node.supervisor.message and "a bug in the core" in errors[-1]
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
