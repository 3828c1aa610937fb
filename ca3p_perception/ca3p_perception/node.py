"""ROS 2 node: camera image + CameraInfo -> scene state (the only rclpy file of ca3p_perception).

Subscribes ``camera/image_raw`` (``sensor_msgs/Image``) and ``camera/camera_info`` with sensor-data
QoS (best effort, KEEP_LAST ``qos_depth``); publishes

- ``scene/state`` (``visualization_msgs/MarkerArray``, ``ca3p_msgs_py.codecs.scene_markers``): one
  marker per body ever measured, ``header.stamp`` = the image stamp of that body's last
  measurement, ``color.a`` = confidence ``1 / (1 + reprojection px)``;
- ``/diagnostics``: status ``ca3p_perception: markers`` (markers seen, missing and hidden bodies,
  rejected and unknown ids, world-frame state, time per frame);
- ``perception/debug_image`` (``rgb8``): the image with detected markers and body axes drawn.

Run: ``ros2 run ca3p_perception perception_node --ros-args -p scene:=paper_scene0`` (or
``ca3p-perception-node``). Parameters are declared with descriptions (see ``config/perception.yaml``).
"""

from __future__ import annotations

import sys
import time

import cv2
from ca3p_msgs_py.codecs.diagnostics import ERROR, OK, WARN, diagnostic_array, make_status
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers
from ca3p_msgs_py.codecs.time import time_to_ns
from ca3p_msgs_py.ros.qos import RELIABLE_QOS
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import load_tabletop
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import names

from .debug_image import annotate
from .image_conv import ImageError, camera_from_info, image_to_rgb, rgb_to_image_fields
from .pipeline import FrameResult, PerceptionConfig, ScenePerception
from .tracking import FilterConfig
from .world_frame import WorldFrameConfig

STATUS_NAME = "ca3p_perception: markers"

PARAMS = {
    "scene": ("ur5_tabletop", "scene file or shipped scene name (marker id -> body, heights, shapes)"),
    "tabletop_file": ("", "tabletop.yaml path ('' = the shipped one): dictionary, marker sizes, camera pose"),
    "image_topic": (names.CAMERA_IMAGE, "sensor_msgs/Image topic (rgb8, bgr8, mono8, ...)"),
    "camera_info_topic": (names.CAMERA_INFO, "sensor_msgs/CameraInfo topic"),
    "scene_topic": (names.SCENE_STATE, "visualization_msgs/MarkerArray scene-state output"),
    "debug_image_topic": (names.PERCEPTION_DEBUG_IMAGE, "annotated debug image output"),
    "publish_debug_image": (True, "publish the annotated debug image"),
    "qos_depth": (1, "KEEP_LAST depth of the image and CameraInfo subscriptions"),
    "qos_reliable": (False, "subscribe reliable instead of best effort (sensor-data QoS)"),
    "body_marker_size": (-1.0, "body marker side (m); <= 0: from tabletop.yaml"),
    "reference_id": (-1, "reference marker id; < 0: from tabletop.yaml"),
    "reference_size": (-1.0, "reference marker side (m); <= 0: from tabletop.yaml"),
    "marker_thickness": (0.0005, "marker height above the body's top face (m); the sim lifts markers 0.5 mm"),
    "world_frame_source": ("tabletop", "'reference' (camera pose from the reference marker, no extrinsic "
                                       "calibration) or 'tabletop' (camera pose from tabletop.yaml)"),
    "max_reprojection_px": (1.5, "reject a body marker whose fitted square reprojects worse (px RMS)"),
    "side_tolerance": (0.12, "reject a body marker whose measured side is off by more than this fraction"),
    "filter_enabled": (True, "alpha-beta filter on the body poses (False: raw measurements)"),
    "filter_alpha": (0.85, "alpha-beta filter position gain"),
    "filter_beta": (0.5, "alpha-beta filter rate gain"),
    "max_speed": (0.3, "fastest plausible body speed (m/s); faster jumps are rejected"),
}


class PerceptionNode(Node):
    def __init__(self):
        super().__init__("ca3p_perception")
        for key, (default, desc) in PARAMS.items():
            self.declare_parameter(key, default, ParameterDescriptor(description=desc))
        p = {k: self.get_parameter(k).value for k in PARAMS}
        self.p = p
        tabletop = load_tabletop(p["tabletop_file"] or None)
        self.scene = load_scene(p["scene"])
        over = {}
        if p["body_marker_size"] > 0:
            over["body_marker_size"] = float(p["body_marker_size"])
        if p["reference_id"] >= 0:
            over["reference_id"] = int(p["reference_id"])
        if p["reference_size"] > 0:
            over["reference_size"] = float(p["reference_size"])
        cfg = PerceptionConfig.from_tabletop(
            tabletop, marker_thickness=float(p["marker_thickness"]),
            max_reprojection_px=float(p["max_reprojection_px"]), side_tolerance=float(p["side_tolerance"]),
            world=WorldFrameConfig(source=str(p["world_frame_source"])),
            filter=FilterConfig(alpha=float(p["filter_alpha"]), beta=float(p["filter_beta"]),
                                max_speed=float(p["max_speed"]), enabled=bool(p["filter_enabled"])), **over)
        self.core = ScenePerception(self.scene, cfg, tabletop)
        qos = QoSProfile(depth=max(1, int(p["qos_depth"])), history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE if p["qos_reliable"] else ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Image, p["image_topic"], self.on_image, qos)
        self.create_subscription(CameraInfo, p["camera_info_topic"], self.on_info, qos)
        self.scene_pub = self.create_publisher(MarkerArray, p["scene_topic"], RELIABLE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, RELIABLE_QOS)
        self.debug_pub = self.create_publisher(Image, p["debug_image_topic"], qos)
        self.info_problem = "no CameraInfo received yet"
        self.info_size = (0, 0)
        self.frames = 0
        self.get_logger().info(f"perception for scene {self.scene.name!r}, world frame from {cfg.world.source}")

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
        t0 = time.perf_counter()
        stamp_ns = time_to_ns(msg.header.stamp)
        try:
            rgb = image_to_rgb(msg.encoding, msg.height, msg.width, msg.step, msg.data)
        except ImageError as exc:
            self.publish_status(stamp_ns, ERROR, f"image skipped: {exc}", {})
            return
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
        dt = time.perf_counter() - t0
        self.publish_result(res, dt)
        if self.p["publish_debug_image"] and self.debug_pub.get_subscription_count() > 0:
            f = rgb_to_image_fields(annotate(rgb, res, self.core))
            img = Image(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step)
            img.data = f.data
            img.header.stamp, img.header.frame_id = msg.header.stamp, msg.header.frame_id
            self.debug_pub.publish(img)
        self.frames += 1

    def publish_result(self, res: FrameResult, dt: float) -> None:
        level = OK if res.ok and not res.missing else (WARN if res.ok else ERROR)
        values = {"frames": self.frames, "markers_seen": " ".join(map(str, res.seen_ids)),
                  "bodies_measured": sum(e.seen_now for e in res.bodies.values()),
                  "missing_bodies": " ".join(res.missing), "hidden_bodies": " ".join(res.hidden),
                  "rejected": "; ".join(f"{i}: {r}" for i, r in res.rejected),
                  "unknown_ids": " ".join(map(str, res.unknown_ids)), "reference_seen": res.reference_seen,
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
    return run_node(PerceptionNode, argv, doc=__doc__, usage="perception_node [--ros-args -p scene:=NAME ...]")


if __name__ == "__main__":
    sys.exit(main())

