"""The parameters of ``perception_node`` (one table; defaults from :class:`~ca3p_perception.pipeline.PerceptionConfig`,
:class:`~ca3p_perception.world_frame.WorldFrameConfig` and :class:`~ca3p_perception.tracking.FilterConfig`).

The scene, the tabletop, the topics and their QoS are read at start-up only. A change of any other
parameter rebuilds the perception core with the new settings (its filter and world-frame estimate start
afresh); ``publish_debug_image`` takes effect with the next frame.
"""

from __future__ import annotations

from ca3p_msgs_py.parameters import Param, ParamTable, Value, scene_file_param, tabletop_file_param
from ca3p_msgs_py.tabletop import Tabletop

from ca3p_msgs_py import names

from .pipeline import PerceptionConfig
from .tracking import FilterConfig
from .world_frame import WORLD_FRAME_SOURCES, WorldFrameConfig

NODE_NAME = "ca3p_perception"
FROM_TABLETOP = -1  #: ``body_marker_size``: take tabletop.yaml's value

_P, _W, _F = PerceptionConfig, WorldFrameConfig, FilterConfig
TABLE = ParamTable(NODE_NAME, (
    scene_file_param("marker id -> body, heights, shapes"),
    tabletop_file_param("ArUco dictionary, marker sizes, camera pose"),
    Param("image_topic", names.CAMERA_IMAGE, "sensor_msgs/Image topic (rgb8, bgr8, mono8, ...)", read_only=True),
    Param("compressed_image", True, "also take sensor_msgs/CompressedImage (PNG, JPEG) on <image_topic>/compressed, "
          "image_transport's name (a played bag's images); a frame that came on both is used once", read_only=True),
    Param("camera_info_topic", names.CAMERA_INFO, "sensor_msgs/CameraInfo topic", read_only=True),
    Param("scene_topic", names.SCENE_STATE, "visualization_msgs/MarkerArray scene-state output", read_only=True),
    Param("debug_image_topic", names.PERCEPTION_DEBUG_IMAGE, "annotated debug image output", read_only=True),
    Param("publish_debug_image", True, "publish the annotated debug image (drawn only while someone subscribes)"),
    Param("qos_depth", 1, "KEEP_LAST depth of the image and CameraInfo subscriptions", "", 1, 100, read_only=True),
    Param("qos_reliable", False, "subscribe reliable instead of best effort (sensor-data QoS)", read_only=True),
    Param("body_marker_size", float(FROM_TABLETOP), "body marker side; <= 0: tabletop.yaml aruco.body_marker_size",
          "m", -1.0, 1.0),
    Param("marker_thickness", _P.marker_thickness, "marker height above the body's top face", "m", 0.0, 0.05),
    Param("world_frame_source", _W.source, "'reference': camera pose from the reference markers on the table "
          "(tabletop.yaml aruco.references; no extrinsic calibration), averaged over frames; 'tabletop': the camera "
          "pose written in tabletop.yaml (the sim's own camera)",
          choices=WORLD_FRAME_SOURCES),
    Param("max_reprojection_px", _P.max_reprojection_px, "reject a body marker whose fitted square reprojects worse "
          "(RMS)", "px", 0.1, 50.0),
    Param("side_tolerance", _P.side_tolerance, "reject a body marker whose measured side is off by more than this "
          "fraction", "", 0.01, 1.0),
    Param("filter_enabled", _F.enabled, "alpha-beta (constant-velocity) filter on the body poses (false: raw "
          "measurements)"),
    Param("filter_alpha", _F.alpha, "alpha-beta filter position gain", "", 0.01, 1.0),
    Param("filter_beta", _F.beta, "alpha-beta filter rate gain", "", 0.0, 1.0),
    Param("max_speed", _F.max_speed, "fastest plausible body speed; faster jumps are rejected (pushes run at a few "
          "cm/s)", "m/s", 0.01, 10.0),
))

#: changes of these do not rebuild the core
NODE_ONLY = ("publish_debug_image",)


def core_config(values: dict[str, Value], tabletop: Tabletop) -> PerceptionConfig:
    """The perception core's settings: ``tabletop``'s markers and camera, overridden by the parameter values."""
    over: dict[str, object] = {}
    if values["body_marker_size"] > 0:
        over["body_marker_size"] = float(values["body_marker_size"])
    return PerceptionConfig.from_tabletop(
        tabletop, marker_thickness=float(values["marker_thickness"]),
        max_reprojection_px=float(values["max_reprojection_px"]), side_tolerance=float(values["side_tolerance"]),
        world=WorldFrameConfig(source=str(values["world_frame_source"])),
        filter=FilterConfig(alpha=float(values["filter_alpha"]), beta=float(values["filter_beta"]),
                            max_speed=float(values["max_speed"]), enabled=bool(values["filter_enabled"])), **over)
