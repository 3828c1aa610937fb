"""TF over DDS from real node processes: which node publishes which frame, parents, stamps, and poses that agree
with the scene state and the sim's ground truth (docs/contract.md, "TF").

- sim + controller: ``/tf_static`` world -> ``base_link`` (the sim), ``/tf`` world -> ``sim/<body>`` and
  ``sim/rod_tip`` (the sim, equal to its ground-truth markers and rod tip pose of the same stamp) and
  ``rod_tip`` (the controller, the rod tip position it takes in, stamped with it: sim time);
- sim + perception: ``/tf_static`` world -> ``camera_optical_frame`` (perception, equal to the camera pose
  the sim renders from), ``/tf`` world -> each body perception measured (equal to its scene state of the
  same stamp, within millimetres of the ground truth);
- bringup without a sim (a real robot): ``/tf_static`` world -> ``base_link`` from the bringup.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import pytest
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
from ca3p_msgs_py.codecs.time import time_to_ns
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import load_tabletop
from ca3p_msgs_py.testing import wait_until

from ca3p_msgs_py import names

pytestmark = [pytest.mark.ros, pytest.mark.slow]

TF_MESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
SIM_ARGS = ["-p", "renderer:=tiny", "-p", "markers_rate:=0.0", "-p", "real_time_factor:=1.0"]


class TfProbe:
    """The test's node (own context, spun in a thread): /tf, /tf_static and what the frames must agree with."""

    def __init__(self, scene):
        import rclpy
        from ca3p_msgs_py.ros.qos import TF_QOS, TF_STATIC_QOS, qos_for
        from ca3p_msgs_py.ros.spin import SpinThread
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor
        from tf2_msgs.msg import TFMessage
        from visualization_msgs.msg import MarkerArray

        self.rclpy, self.scene = rclpy, scene
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = n = rclpy.create_node("tf_test_probe", context=self.context)
        self.lock = threading.Lock()
        self.tf: list = []  # TFMessage
        self.static: list = []
        self.truth: dict[int, dict] = {}  # stamp ns -> {body: pose}
        self.state: list = []  # MarkerArray of scene/state
        self.rod: dict[int, np.ndarray] = {}  # stamp ns -> tip position
        self.camera_pose: list = []
        n.create_subscription(TFMessage, names.TF, self._add(self.tf), TF_QOS)
        n.create_subscription(TFMessage, names.TF_STATIC, self._add(self.static), TF_STATIC_QOS)
        n.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, self._on_truth, qos_for(names.SCENE_GROUND_TRUTH))
        n.create_subscription(MarkerArray, names.SCENE_STATE, self._add(self.state), qos_for(names.SCENE_STATE))
        n.create_subscription(PoseStamped, names.ROD_TIP_POSE, self._on_rod, qos_for(names.ROD_TIP_POSE))
        n.create_subscription(PoseStamped, names.CAMERA_POSE, self._add(self.camera_pose), qos_for(names.CAMERA_POSE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.spin = SpinThread(self.executor)

    def _add(self, into: list):
        def add(msg):
            with self.lock:
                into.append(msg)
        return add

    def _on_truth(self, msg):
        bodies = markers_to_scene(msg, self.scene).bodies
        with self.lock:
            for name, m in bodies.items():
                self.truth.setdefault(m.stamp_ns, {})[name] = m.pose

    def _on_rod(self, msg):
        p = msg.pose.position
        with self.lock:
            self.rod[time_to_ns(msg.header.stamp)] = np.array([p.x, p.y, p.z])

    def transforms(self, static: bool = False) -> list:
        with self.lock:
            return [t for m in (self.static if static else self.tf) for t in m.transforms]

    def frames(self, static: bool = False) -> set[str]:
        return {t.child_frame_id for t in self.transforms(static)}

    def publishers(self, topic: str) -> dict[str, str]:
        """{node name: type hash} of the topic's publishers."""
        return {i.node_name: str(i.topic_type_hash) for i in self.node.get_publishers_info_by_topic(topic)}

    def close(self):
        self.spin.stop()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe_for():
    made = []

    def make(scene):
        made.append(TfProbe(scene))
        return made[-1]

    yield make
    for p in made:
        p.close()


def _planar(t) -> tuple[float, float, float]:
    from ca3p_msgs_py.codecs.tf import matrix_from_transform

    T = matrix_from_transform(t)
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])


def _assert_planar_equal(a, b, tol: float, what: str) -> None:
    assert math.hypot(a[0] - b[0], a[1] - b[1]) <= tol and abs(float(wrap_angle(a[2] - b[2]))) <= tol, (what, a, b)


def test_sim_publishes_the_robot_base_and_ground_truth_and_the_controller_the_rod_tip(processes, probe_for):
    from ca3p_controller.node import READY_LOG
    from ca3p_msgs_py.codecs.tf import matrix_from_transform

    scene_name = "paper_scene3"
    scene = load_scene(scene_name)
    probe = probe_for(scene)
    sim = processes.start("ca3p-sim-node", name="sim", ros_args=[
        *SIM_ARGS, "-p", f"scene_file:={scene_name}", "-p", "camera_rate:=0.0"])
    controller = processes.start("ca3p-controller-node", name="controller", ros_args=[
        "-p", f"scene_file:={scene_name}", "-p", "use_sim_time:=true",
        "-p", f"scene_topic:={names.SCENE_GROUND_TRUTH}"])
    assert processes.wait_for_log(controller, READY_LOG, 60.0), processes.logs()
    body_frames = {names.ground_truth_frame(b.name) for b in scene.bodies}

    def matched(frames: set[str], reference: dict) -> int:  # transforms of these frames with a reference stamp
        with probe.lock:
            stamps = set(reference)
        return sum(t.child_frame_id in frames and time_to_ns(t.header.stamp) in stamps for t in probe.transforms())

    # each publisher and subscription is discovered on its own time: wait for enough of each frame to compare
    wait_until(lambda: probe.frames(static=True) and matched(body_frames, probe.truth) >= 3 * len(body_frames)
               and matched({names.SIM_ROD_TIP_FRAME}, probe.rod) >= 5
               and matched({names.ROD_TIP_FRAME}, probe.rod) >= 5, 60.0,
               "the sim's and controller's frames", processes.logs)
    assert sim.poll() is None and controller.poll() is None

    assert probe.publishers(names.TF) == {"ca3p_sim": TF_MESSAGE_HASH, "ca3p_controller": TF_MESSAGE_HASH}
    assert probe.publishers(names.TF_STATIC) == {"ca3p_sim": TF_MESSAGE_HASH}
    (base,) = probe.transforms(static=True)
    assert (base.header.frame_id, base.child_frame_id) == (names.WORLD_FRAME, names.ROBOT_BASE_FRAME)
    expected = load_tabletop().base_pose_for(scene)
    _assert_planar_equal(_planar(base), expected, 1e-9, "base_link")
    assert matrix_from_transform(base)[2, 3] == 0.0

    with probe.lock:
        messages = list(probe.tf)
        truth, rod = dict(probe.truth), dict(probe.rod)
    assert probe.frames() == body_frames | {names.SIM_ROD_TIP_FRAME, names.ROD_TIP_FRAME}
    checked_bodies = checked_tips = checked_rod = 0
    for msg in messages:
        frames = {t.child_frame_id for t in msg.transforms}
        # one message, one publisher: the sim's ground truth together, the controller's rod tip alone
        assert frames in (body_frames | {names.SIM_ROD_TIP_FRAME}, {names.ROD_TIP_FRAME}), frames
        for t in msg.transforms:
            assert t.header.frame_id == names.WORLD_FRAME
            stamp = time_to_ns(t.header.stamp)
            assert stamp < 10**15  # sim time (the test runs for seconds), not the wall clock
            if t.child_frame_id in body_frames and stamp in truth:
                name = t.child_frame_id.removeprefix("sim/")
                _assert_planar_equal(_planar(t), truth[stamp][name], 1e-9, t.child_frame_id)
                checked_bodies += 1
            elif t.child_frame_id == names.SIM_ROD_TIP_FRAME and stamp in rod:
                assert matrix_from_transform(t)[:3, 3] == pytest.approx(rod[stamp], abs=1e-12)
                checked_tips += 1
            elif t.child_frame_id == names.ROD_TIP_FRAME and stamp in rod:
                tr = t.transform
                assert [tr.translation.x, tr.translation.y, tr.translation.z] == pytest.approx(rod[stamp], abs=1e-12)
                assert (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w) == (0.0, 0.0, 0.0, 1.0)
                checked_rod += 1
    assert checked_bodies >= 3 * len(scene.bodies) and checked_tips >= 3 and checked_rod >= 3, (
        checked_bodies, checked_tips, checked_rod)


@pytest.mark.parametrize("source", ["tabletop", "reference"])
def test_perception_publishes_the_camera_frame_and_each_measured_body(processes, probe_for, source):
    from ca3p_msgs_py.codecs.tf import matrix_from_transform
    from ca3p_msgs_py.transforms import matrix_from_quaternion

    scene_name = "paper_scene3"  # boxes and polygons, movable and fixed
    scene = load_scene(scene_name)
    probe = probe_for(scene)
    sim = processes.start("ca3p-sim-node", name="sim", ros_args=[
        *SIM_ARGS, "-p", f"scene_file:={scene_name}", "-p", "camera_rate:=10.0", "-p", "real_time_factor:=0.5"])
    per = processes.start("ca3p-perception-node", name="perception", ros_args=[
        "-p", f"scene_file:={scene_name}", "-p", f"world_frame_source:={source}", "-p", "use_sim_time:=true"])
    bodies = {b.name for b in scene.bodies}

    def measured_stamps() -> dict:  # (body, stamp) -> pose, from scene/state
        with probe.lock:
            states = list(probe.state)
        return {(name, m.stamp_ns): m.pose for st in states for name, m in markers_to_scene(st, scene).bodies.items()}

    def n_matched() -> int:  # perceived transforms with a scene state of the same body and stamp
        known = measured_stamps()
        return sum((t.child_frame_id, time_to_ns(t.header.stamp)) in known for t in probe.transforms())

    # /tf and scene/state are discovered each on its own time: wait for enough of both together
    wait_until(lambda: probe.frames() >= bodies and probe.camera_pose and probe.truth and n_matched() >= 3 * len(bodies)
               and names.CAMERA_OPTICAL_FRAME in probe.frames(static=True), 90.0, "perception's frames",
               processes.logs)
    assert sim.poll() is None and per.poll() is None

    assert probe.publishers(names.TF_STATIC) == {"ca3p_sim": TF_MESSAGE_HASH, "ca3p_perception": TF_MESSAGE_HASH}
    assert set(probe.publishers(names.TF)) == {"ca3p_sim", "ca3p_perception"}
    camera = [t for t in probe.transforms(static=True) if t.child_frame_id == names.CAMERA_OPTICAL_FRAME][-1]
    assert camera.header.frame_id == names.WORLD_FRAME
    assert time_to_ns(camera.header.stamp) < 10**15  # the node's clock on sim time
    pose = probe.camera_pose[-1].pose  # where the sim renders from
    T_true = np.eye(4)
    T_true[:3, :3] = matrix_from_quaternion((pose.orientation.x, pose.orientation.y, pose.orientation.z,
                                             pose.orientation.w))
    T_true[:3, 3] = (pose.position.x, pose.position.y, pose.position.z)
    T = matrix_from_transform(camera)
    tol_m, tol_rad = (1e-9, 1e-9) if source == "tabletop" else (0.01, 0.01)
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) <= tol_m, (T, T_true)
    angle = math.acos(min(1.0, (np.trace(T[:3, :3].T @ T_true[:3, :3]) - 1.0) / 2.0))
    assert angle <= tol_rad, angle

    with probe.lock:
        truth = dict(probe.truth)
    measured = measured_stamps()
    truth_now = truth[max(truth)]  # the bodies stay where they are: nothing pushes them
    perceived = [t for t in probe.transforms() if not t.child_frame_id.startswith("sim/")]
    matched = 0
    for t in perceived:
        assert t.header.frame_id == names.WORLD_FRAME and t.child_frame_id in bodies
        assert matrix_from_transform(t)[2, 3] == 0.0
        key = (t.child_frame_id, time_to_ns(t.header.stamp))
        if key in measured:
            _assert_planar_equal(_planar(t), measured[key], 1e-9, key)
            matched += 1
        x, y, yaw = _planar(t)
        gt = truth_now[t.child_frame_id]
        assert math.hypot(x - gt[0], y - gt[1]) < 0.005 and abs(float(wrap_angle(yaw - gt[2]))) < math.radians(2), (
            t.child_frame_id, (x, y, yaw), gt)
    assert matched >= 3 * len(bodies), matched


def test_bringup_without_a_sim_publishes_the_robot_base(processes, probe_for, tmp_path):
    from ca3p_msgs_py.process import resolve_executable

    scene = load_scene("ur5_tabletop")
    probe = probe_for(scene)
    bringup = processes.start([resolve_executable("ca3p-bringup"), "--scene", "ur5_tabletop", "--nodes", "planner",
                               "--no-record", "--time-limit", "120", "--ready-timeout", "90",
                               "--out", str(Path(tmp_path) / "run")], name="bringup")
    wait_until(lambda: names.ROBOT_BASE_FRAME in probe.frames(static=True), 90.0, "the bringup's base_link",
               processes.logs)
    assert bringup.poll() is None
    assert probe.publishers(names.TF_STATIC) == {"ca3p_bringup": TF_MESSAGE_HASH}
    (base,) = probe.transforms(static=True)
    assert (base.header.frame_id, base.child_frame_id) == (names.WORLD_FRAME, names.ROBOT_BASE_FRAME)
    _assert_planar_equal(_planar(base), load_tabletop().base_pose_for(scene), 1e-9, "base_link")
