"""The controller node in the loop over DDS: sim, planner and controller each in their own process.

The sim runs in lockstep with the pusher commands and at most at real time (no camera; the controller
and the planner read its ground-truth scene), planner and controller run on sim time. The test sends a goal on
``goal_pose`` (paper_scene4, a goal 14 cm away that needs one face switch, so a whole retrieval
fits in the test), and checks: the controller calls /plan and executes that plan only (a control
sequence with a foreign id, published by the test before the answer and again while pushing, is
ignored), the pusher commands are non-zero and the status phases go approach -> contact -> push,
``controller/pause`` holds the rod still mid-push (and the run then still succeeds),
``controller/stop`` stops the rod during the next run.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")  # noqa: F841

from ca3p_msgs_py.codecs.diagnostics import find_status, values_from_status  # noqa: E402
from ca3p_msgs_py.codecs.plan_msgs import plan_to_trajectory  # noqa: E402
from ca3p_msgs_py.codecs.plan_request import velocity_from_twist  # noqa: E402
from ca3p_msgs_py.codecs.pose import pose_stamped  # noqa: E402
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene  # noqa: E402
from ca3p_msgs_py.codecs.time import time_to_ns  # noqa: E402
from ca3p_msgs_py.ros.qos import LATCHED_QOS, qos_for  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.testing import synthetic_plan, wait_until  # noqa: E402

from ca3p_msgs_py import names  # noqa: E402

pytestmark = pytest.mark.ros

SCENE = "paper_scene4"
GOAL = (0.15, 0.10, 1.570796)  #: free of the fixed bodies; the planner's answer switches faces once
STATUS = "ca3p_controller: execution"
FOREIGN_IDS = (4_242_000_000_001, 4_242_000_000_002)
#: wall s. The lockstep sim can stop between two /clock messages short of the controller's next tick
#: (it publishes /clock only while stepping), and then both wait; after this wait the sim steps on, paced
#: at real time (so the rod runs on for at most about a clock period), until the next command.
LOCKSTEP_WAIT = 0.1


class Probe:
    """The test's node (own context, spun in a thread): what the three nodes say, and the test's inputs."""

    def __init__(self, scene):
        from ca3p_msgs_py.ros.spin import SpinThread
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Path
        from rclpy.executors import SingleThreadedExecutor
        from std_srvs.srv import SetBool, Trigger
        from trajectory_msgs.msg import JointTrajectory
        from visualization_msgs.msg import MarkerArray

        self.scene = scene
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("controller_test_probe", context=self.context)
        self.status: list[tuple[float, dict]] = []  # (sim s, values)
        self.cmds: list[tuple[float, np.ndarray]] = []  # (sim s, velocity)
        self.target: list[tuple[float, tuple]] = []  # (sim s, pose)
        self.rod: list[tuple[float, np.ndarray]] = []  # (sim s, tip)
        self.paths: list[int] = []  # plan ids on plan/path
        n = self.node
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos_for(names.DIAGNOSTICS))
        n.create_subscription(TwistStamped, names.PUSHER_COMMAND, self._on_cmd, qos_for(names.PUSHER_COMMAND))
        n.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, self._on_truth, qos_for(names.SCENE_GROUND_TRUTH))
        n.create_subscription(PoseStamped, names.ROD_TIP_POSE, self._on_rod, qos_for(names.ROD_TIP_POSE))
        n.create_subscription(Path, names.PLAN_PATH, lambda m: self.paths.append(time_to_ns(m.header.stamp)),
                              LATCHED_QOS)
        self.goal_pub = n.create_publisher(PoseStamped, names.GOAL_POSE, qos_for(names.GOAL_POSE))
        self.control_pub = n.create_publisher(JointTrajectory, names.PLAN_CONTROL, LATCHED_QOS)
        self.stop_client = n.create_client(Trigger, names.CONTROLLER_STOP)
        self.pause_client = n.create_client(SetBool, names.CONTROLLER_PAUSE)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.spin = SpinThread(self.executor)

    def _on_diag(self, msg):
        st = find_status(msg, STATUS)
        if st is not None:
            self.status.append((time_to_ns(msg.header.stamp) * 1e-9, values_from_status(st)))

    def _on_cmd(self, msg):
        v, stamp = velocity_from_twist(msg)
        self.cmds.append((stamp * 1e-9, np.asarray(v, float)))

    def _on_truth(self, msg):
        body = markers_to_scene(msg, self.scene).bodies.get(self.scene.target.name)
        if body is not None:
            self.target.append((body.stamp_ns * 1e-9, tuple(body.pose)))

    def _on_rod(self, msg):
        p = msg.pose.position
        self.rod.append((time_to_ns(msg.header.stamp) * 1e-9, np.array([p.x, p.y, p.z])))

    def last(self) -> dict:
        return self.status[-1][1] if self.status else {}

    def now(self) -> float:
        """Latest sim time seen (s)."""
        return max([s[0] for s in self.status[-1:]] + [r[0] for r in self.rod[-1:]] + [0.0])

    def call(self, client, request, timeout: float = 15.0):
        assert client.wait_for_service(timeout_sec=15.0), f"{client.srv_name} did not appear"
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), f"no answer from {client.srv_name}"
        return future.result()

    def pause(self, on: bool):
        from std_srvs.srv import SetBool

        return self.call(self.pause_client, SetBool.Request(data=bool(on)))

    def stop(self):
        from std_srvs.srv import Trigger

        return self.call(self.stop_client, Trigger.Request())

    def send_goal(self, goal):
        self.goal_pub.publish(pose_stamped(goal, 0))

    def publish_foreign(self, plan_id: int):
        pose = self.target[-1][1]
        scene = self.scene.with_poses({self.scene.target.name: pose})
        self.control_pub.publish(plan_to_trajectory(synthetic_plan(scene, plan_id=plan_id), scene))

    def close(self):
        self.spin.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _displacement(samples, t0: float, t1: float) -> float:
    pts = np.array([p for t, p in samples if t0 <= t <= t1])
    assert len(pts) >= 5, f"only {len(pts)} samples between {t0:.2f} and {t1:.2f} s"
    return float(np.max(np.linalg.norm(pts - pts[0], axis=1)))


def test_controller_node_plans_executes_pauses_stops_and_ignores_foreign_plans(processes):
    from ca3p_controller.node import READY_LOG
    from ca3p_planner.node import READY_LOG as PLANNER_READY

    scene = load_scene(SCENE)
    truth = f"scene_topic:={names.SCENE_GROUND_TRUTH}"
    sim = processes.start("ca3p-sim-node", name="sim", ros_args=[
        "-p", f"scene_file:={SCENE}", "-p", "renderer:=tiny", "-p", "camera_rate:=0.0", "-p", "markers_rate:=0.0",
        "-p", "real_time_factor:=1.0", "-p", "lockstep:=true", "-p", "lockstep_period:=0.04",
        "-p", f"lockstep_wait:={LOCKSTEP_WAIT}"])
    planner = processes.start("ca3p-planner-node", name="planner", ros_args=[
        "-p", f"scene_file:={SCENE}", "-p", "use_sim_time:=true", "-p", truth, "-p", "seed:=0",
        "-p", "time_limit:=20.0"])
    params = Path(__file__).resolve().parents[2] / "ca3p_controller" / "config" / "controller.yaml"
    controller = processes.start("ca3p-controller-node", name="controller", ros_args=[
        "--params-file", str(params), "-p", f"scene_file:={SCENE}", "-p", "use_sim_time:=true", "-p", truth])
    logs = processes.logs
    assert processes.wait_for_log(controller, READY_LOG, 60.0), logs()
    assert processes.wait_for_log(planner, PLANNER_READY, 90.0), logs()
    probe = Probe(scene)
    try:
        wait_until(lambda: probe.status and probe.target and probe.rod, 30.0, "controller status and sim state", logs)
        assert probe.last()["state"] == "idle"
        wait_until(lambda: probe.goal_pub.get_subscription_count() > 0
                   and probe.control_pub.get_subscription_count() > 0,
                   20.0, "the controller's goal and plan/control subscriptions")
        start = np.array(probe.target[-1][1])
        probe.publish_foreign(FOREIGN_IDS[0])  # before the answer: must not be executed
        t_goal = time.monotonic()
        probe.send_goal(GOAL)
        wait_until(lambda: probe.last().get("plan_id", 0) != 0 and probe.last().get("state") == "executing",
                   60.0, "the controller executing a plan", logs)
        plan_id = probe.last()["plan_id"]
        wait_until(lambda: plan_id in probe.paths, 10.0, "the planner's path")
        assert plan_id not in FOREIGN_IDS and plan_id == probe.paths[-1]
        assert "/plan request 1 sent" in controller.log_text()

        def in_push(segment=None):
            v = probe.last()
            return v.get("phase") == "push" and (segment is None or v.get("segment") == segment)
        wait_until(lambda: in_push(1), 120.0, "the push after the face switch", logs)
        probe.publish_foreign(FOREIGN_IDS[1])  # while pushing: must change nothing
        t_pause_req = probe.now()
        wait_until(lambda: probe.now() > t_pause_req + 0.3 and in_push(), 20.0, "0.3 s of pushing", logs)
        assert probe.pause(True).success
        t_paused = probe.now()
        pushing = [np.linalg.norm(v[:2]) for t, v in probe.cmds if t_pause_req <= t <= t_paused]
        assert pushing and max(pushing) > 0.01, "the rod was not moving before the pause"
        wait_until(lambda: probe.now() > t_paused + 1.5, 30.0, "1.5 s of pause", logs)
        held = _displacement(probe.rod, t_paused + 0.3, t_paused + 1.5)
        held_cmds = [v for t, v in probe.cmds if t_paused + 0.1 <= t <= t_paused + 1.5]
        assert held_cmds and all(np.all(v == 0.0) for v in held_cmds), "the pusher moved while paused"
        assert held < 0.001, f"the rod moved {held * 1e3:.2f} mm while paused"
        assert probe.last()["phase"] == "push"  # paused, not abandoned
        assert probe.pause(False).success
        wait_until(lambda: probe.last().get("state") in ("succeeded", "failed", "stopped"), 120.0, "the end of the run",
                   logs)
        run_wall = time.monotonic() - t_goal
        end = probe.last()
        phases = [v["phase"] for _, v in probe.status]
        order = [p for k, p in enumerate(phases) if k == 0 or p != phases[k - 1]]
        for a, b in (("approach", "contact"), ("contact", "push"), ("push", "switch"), ("switch", "contact")):
            assert any(order[k] == a and order[k + 1] == b for k in range(len(order) - 1)), (a, b, order)
        speeds = [np.linalg.norm(v) for t, v in probe.cmds]
        assert max(speeds) > 0.03, "the pusher was never commanded"
        # only the planner's answers ran (a replan, when the first plan ends off the goal on a loaded
        # machine, is the controller doing its job; a foreign id never runs)
        executed = {v["plan_id"] for _, v in probe.status if v["state"] == "executing"}
        assert plan_id in executed and executed <= set(probe.paths), (executed, probe.paths)
        assert not executed & set(FOREIGN_IDS)
        assert f"control sequence {FOREIGN_IDS[1]} ignored" in controller.log_text()
        assert end["state"] == "succeeded" and end["result"] == "success", (end, logs()[-4000:])
        assert end["replans"] <= 2 and end["face_switches"] >= 1, end
        final = np.array(probe.target[-1][1])
        before, after = np.hypot(*(start[:2] - GOAL[:2])), np.hypot(*(final[:2] - GOAL[:2]))
        print(f"run: {run_wall:.1f} s wall, {len(probe.status)} status ticks, {end['replans']} replans; target "
              f"{before * 1e3:.0f} mm -> {after * 1e3:.1f} mm from the goal; phases {' > '.join(order)}")
        assert after < 0.015 and before - after > 0.1

        # a second run (back to the start); stop it while the rod moves
        probe.send_goal(tuple(start))
        wait_until(lambda: probe.last().get("state") == "executing" and probe.cmds and
                   np.linalg.norm(probe.cmds[-1][1]) > 0.02, 60.0, "the second run moving the rod", logs)
        assert probe.stop().success
        t_stop = probe.now()
        wait_until(lambda: probe.now() > t_stop + 1.0, 30.0, "1 s after the stop", logs)
        assert probe.last()["state"] == "stopped" and probe.last()["result"] == "stopped"
        assert all(np.all(v == 0.0) for t, v in probe.cmds if t > t_stop + 0.05)
        moved = _displacement(probe.rod, t_stop + 0.3, t_stop + 1.0)
        assert moved < 0.001, f"the rod moved {moved * 1e3:.2f} mm after the stop"
        assert sim.poll() is None and planner.poll() is None and controller.poll() is None, logs()
    except AssertionError:
        print(logs()[-12000:])  # shown with the failure
        raise
    finally:
        probe.close()


def test_the_node_declares_its_table_each_parameter_at_the_table_default():
    """The node declares exactly ca3p_controller.parameters.TABLE (config/controller.yaml holds only overrides:
    tests/integration/test_node_parameters.py), each at its default, the range in its descriptor."""
    from ca3p_controller.node import ControllerNode
    from ca3p_controller.parameters import TABLE

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = ControllerNode(context=context)
        # rclpy's own parameters are not the node's (use_sim_time is set per launch)
        declared = {name: prm.value for name, prm in node._parameters.items()
                    if name not in ("start_type_description_service", "use_sim_time")}
        replans = node.describe_parameter("max_replans")
        scene = node.describe_parameter("scene_file")
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert declared == TABLE.defaults()
    for name, value in declared.items():
        assert type(TABLE[name].default) is type(value), name
    assert (replans.integer_range[0].from_value, replans.integer_range[0].to_value) == (0, 100)
    assert scene.read_only and not replans.read_only


def test_the_node_refuses_goals_it_cannot_reach_with_a_clear_reason():
    """A goal outside the workspace, with a zero quaternion or in another frame starts no run."""
    from ca3p_controller.node import ControllerNode
    from ca3p_controller.supervisor import RunState

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = ControllerNode(context=context, parameter_overrides=[
            rclpy.parameter.Parameter("scene_file", value=SCENE)])
        errors = []
        node.get_logger().error = lambda text, **kw: errors.append(text)  # what the node tells the user
        node.on_goal(pose_stamped((0.25, 0.8, 0.0)))
        assert "outside the workspace" in errors[-1] and "0.8" in errors[-1]
        zero = pose_stamped((0.25, 0.3, 0.0))
        zero.pose.orientation.w = 0.0
        node.on_goal(zero)
        assert "zero quaternion" in errors[-1]
        node.on_goal(pose_stamped((0.25, 0.3, 0.0), frame_id="camera_optical_frame"))
        assert "frame" in errors[-1]
        assert node.supervisor.state is RunState.IDLE and len(errors) == 3
        node.on_goal(pose_stamped(GOAL))
        # a run starts by clearing the camera's view of the target (tabletop.yaml's camera), then asks /plan
        assert node.supervisor.state is RunState.CLEARING and node.supervisor.goal == pytest.approx(GOAL)
        from ca3p_msgs_py.tabletop import load_tabletop
        cfg = node.supervisor.cfg
        assert cfg.clear_view and cfg.camera_position == pytest.approx(tuple(load_tabletop().camera.position))
        assert cfg.stale_time_s == cfg.executor.stale_time == 3.0 and cfg.executor.max_lag == 1.5
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
