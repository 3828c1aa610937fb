"""ROS 2 node: camera image + CameraInfo -> scene state (the only rclpy file of ca3p_perception).

Subscribes ``camera/image_raw`` (``sensor_msgs/Image``), ``camera/image_raw/compressed``
(``sensor_msgs/CompressedImage``, image_transport's ``compressed`` topic, what a bag of a run holds;
``compressed_image``) and ``camera/camera_info`` with sensor-data QoS (best effort, KEEP_LAST
``qos_depth``); a frame that arrives on both image topics (same stamp) is used once; publishes

- ``scene/state`` (``visualization_msgs/MarkerArray``, ``ca3p_msgs_py.codecs.scene_markers``): one
  marker per body ever measured, ``header.stamp`` = the image stamp of that body's last
  measurement, ``color.a`` = confidence ``1 / (1 + reprojection px)``;
- ``/diagnostics``: status ``ca3p_perception: markers`` (markers seen, missing and hidden bodies,
  rejected and unknown ids, world-frame state, time per frame);
- ``perception/debug_image`` (``rgb8``): the image with detected markers and body axes drawn;
- ``/tf_static`` world -> ``camera_optical_frame`` (the world frame's source: ``tabletop.yaml`` at start, or
  the reference-marker estimate, sent again when it changes), ``/tf`` world -> each body measured in an image
  (frame = body name, stamped with that image).

Run: ``ros2 run ca3p_perception perception_node --ros-args -p scene_file:=paper_scene0`` (or
``ca3p-perception-node``). Parameters: ``perception_node --help`` (:mod:`ca3p_perception.parameters`).
"""

from __future__ import annotations

import sys
import time

import cv2
import numpy as np
from ca3p_msgs_py.codecs.diagnostics import ERROR, OK, WARN, diagnostic_array, make_status
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers
from ca3p_msgs_py.codecs.tf import scene_transforms, transform_from_matrix
from ca3p_msgs_py.codecs.time import time_to_ns
from ca3p_msgs_py.ros.parameters import declare_table
from ca3p_msgs_py.ros.qos import RELIABLE_QOS
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.ros.tf import StaticTfPublisher, TfPublisher
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import load_tabletop
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import names

from .debug_image import annotate
from .image_conv import ImageError, camera_from_info, compressed_to_rgb, image_to_rgb, rgb_to_image_fields
from .parameters import NODE_NAME, NODE_ONLY, TABLE, core_config
from .pipeline import FrameResult, ScenePerception

STATUS_NAME = "ca3p_perception: markers"

class PerceptionNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        p = declare_table(self, TABLE, apply=self.on_parameters)
        self.p = p
        self.tabletop = load_tabletop(p["tabletop_file"] or None)
        self.scene = load_scene(p["scene_file"])
        cfg = core_config(p, self.tabletop)
        self.core = ScenePerception(self.scene, cfg, self.tabletop)
        qos = QoSProfile(depth=max(1, int(p["qos_depth"])), history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE if p["qos_reliable"] else ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Image, p["image_topic"], self.on_image, qos)
        if p["compressed_image"]:
            self.create_subscription(CompressedImage, p["image_topic"].rstrip("/") + "/compressed", self.on_compressed,
                                     qos)
        self.create_subscription(CameraInfo, p["camera_info_topic"], self.on_info, qos)
        self.scene_pub = self.create_publisher(MarkerArray, p["scene_topic"], RELIABLE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, RELIABLE_QOS)
        self.debug_pub = self.create_publisher(Image, p["debug_image_topic"], qos)
        self.tf, self.tf_static = TfPublisher(self), StaticTfPublisher(self)
        self.camera_T: np.ndarray | None = None  # T_world_optical last sent on /tf_static
        self.publish_camera_frame()
        self.info_problem = "no CameraInfo received yet"
        self.info_size = (0, 0)
        self.frames = 0
        self._last_frame: tuple[int, str] | None = None  # (stamp ns, transport) of the last image used
        self.get_logger().info(f"perception for scene {self.scene.name!r}, world frame from {cfg.world.source}")

    def on_parameters(self, changed: dict) -> None:
        """Accepted changes (checked against ``TABLE``): the core is rebuilt with them, the intrinsics kept."""
        self.p = {**self.p, **changed}
        if set(changed) - set(NODE_ONLY):
            intrinsics = (self.core.K, self.core.D) if self.core.K is not None else None
            self.core = ScenePerception(self.scene, core_config(self.p, self.tabletop), self.tabletop)
            if intrinsics is not None:
                self.core.set_intrinsics(*intrinsics)
            self.publish_camera_frame()
        self.get_logger().info(f"parameters changed: {changed}")

    def on_info(self, msg: CameraInfo) -> None:
        try:
            K, D = camera_from_info(msg.k, msg.d, msg.width, msg.height)
        except ImageError as exc:
            if self.info_problem != str(exc):
                self.get_logger().error(f"CameraInfo skipped: {exc}")
            self.info_problem = str(exc)
            self.core.K = None
            return
        self.info_problem = ""
        self.info_size = (int(msg.width), int(msg.height))
        self.core.set_intrinsics(K, D)

    def on_image(self, msg: Image) -> None:
        self.take_image(msg, "raw", lambda: image_to_rgb(msg.encoding, msg.height, msg.width, msg.step, msg.data))

    def on_compressed(self, msg: CompressedImage) -> None:
        self.take_image(msg, "compressed", lambda: compressed_to_rgb(msg.format, msg.data))

    def take_image(self, msg, transport: str, decode) -> None:
        """Decode and process one frame, unless it came on the other transport already (that one used a frame
        at least as new)."""
        t0 = time.perf_counter()
        stamp_ns = time_to_ns(msg.header.stamp)
        if self._last_frame is not None and self._last_frame[1] != transport and stamp_ns <= self._last_frame[0]:
            return
        try:
            rgb = decode()
        except ImageError as exc:
            self.publish_status(stamp_ns, ERROR, f"image skipped: {exc}", {})
            return
        self._last_frame = (stamp_ns, transport)
        if self.core.K is None:
            self.publish_status(stamp_ns, ERROR, f"image skipped: {self.info_problem}", {})
            return
        if (rgb.shape[1], rgb.shape[0]) != self.info_size:
            self.publish_status(stamp_ns, ERROR, f"image skipped: image is {rgb.shape[1]}x{rgb.shape[0]}, CameraInfo "
                                f"says {self.info_size[0]}x{self.info_size[1]}", {})
            return
        res = self.core.process(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), stamp_ns)
        if res.ok:
            est = res.bodies
            scene = self.scene.with_poses({n: e.pose for n, e in est.items()})
            out = scene_to_markers(scene, {n: int(e.stamp_ns) for n, e in est.items()},
                                   {n: float(e.confidence) for n, e in est.items()})
            self.scene_pub.publish(out)
            self.tf.send(scene_transforms(scene, {n: int(e.stamp_ns) for n, e in est.items() if e.seen_now}))
        self.publish_camera_frame()
        dt = time.perf_counter() - t0
        self.publish_result(res, dt)
        if self.p["publish_debug_image"] and self.debug_pub.get_subscription_count() > 0:
            f = rgb_to_image_fields(annotate(rgb, res, self.core))
            img = Image(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step)
            img.data = f.data
            img.header.stamp, img.header.frame_id = msg.header.stamp, msg.header.frame_id
            self.debug_pub.publish(img)
        self.frames += 1

    def publish_camera_frame(self) -> None:
        """/tf_static world -> camera optical frame, when the world frame is known and differs from the last sent."""
        T = self.core.world.current()
        if T is not None and (self.camera_T is None or not np.array_equal(T, self.camera_T)):
            self.camera_T = np.array(T)
            stamp_ns = self.get_clock().now().nanoseconds
            self.tf_static.send([transform_from_matrix(names.CAMERA_OPTICAL_FRAME, stamp_ns, T)])

    def publish_result(self, res: FrameResult, dt: float) -> None:
        level = OK if res.ok and not res.missing else (WARN if res.ok else ERROR)
        values = {"frames": self.frames, "markers_seen": " ".join(map(str, res.seen_ids)),
                  "bodies_measured": sum(e.seen_now for e in res.bodies.values()),
                  "missing_bodies": " ".join(res.missing), "hidden_bodies": " ".join(res.hidden),
                  "rejected": "; ".join(f"{i}: {r}" for i, r in res.rejected),
                  "unknown_ids": " ".join(map(str, res.unknown_ids)), "reference_seen": res.reference_seen,
                  "references_seen": " ".join(map(str, res.references_seen)),
                  "world_frame_source": res.world_source, "time_per_frame_ms": round(dt * 1e3, 2)}
        for n, e in res.bodies.items():
            values[f"{n}/reprojection_px"] = round(e.reprojection_px, 3)
        self.publish_status(res.stamp_ns, level, res.status, values)

    def publish_status(self, stamp_ns: int, level: int, message: str, values: dict) -> None:
        if level == ERROR:
            self.get_logger().warning(message, throttle_duration_sec=2.0)
        st = make_status(STATUS_NAME, level, message, values, hardware_id="camera")
        self.diag_pub.publish(diagnostic_array([st], int(stamp_ns)))


def main(argv=None) -> int:
    """Entry point of ``perception_node``."""
    return run_node(PerceptionNode, argv, doc=__doc__, params=TABLE,
                    usage="perception_node [--ros-args -p scene_file:=NAME ...]")


if __name__ == "__main__":
    sys.exit(main())

