"""``ca3p-calibrate``: the camera's pose in ``world`` from the reference markers on the table, written as YAML.

Subscribes the camera's ``sensor_msgs/Image`` and ``sensor_msgs/CameraInfo`` (sensor-data QoS, as
perception does), takes ``--frames`` images once the intrinsics are known, solves the camera pose from
the reference markers of the tabletop file (``aruco.references``;
:class:`ca3p_perception.calibration.CameraCalibrator`) and writes it in ``tabletop.yaml``'s ``camera``
format to ``--out`` (paste it into a copy of ``tabletop.yaml``, or point ``CA3P_TABLETOP`` at such a
copy, for perception's ``world_frame_source: tabletop``). It prints the mean reprojection error of the
reference corners, the spread of the per-frame poses and the difference from the tabletop file's camera.

Exit codes: 0 written; 2 bad input: no CameraInfo or too few images before ``--timeout`` (wall s), no
reference marker seen in any frame, a malformed image or CameraInfo, a bad argument.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import yaml
from ca3p_msgs_py.tabletop import load_tabletop
from ca3p_perception.calibration import CalibrationError, CameraCalibrator, camera_yaml, pose_difference
from ca3p_perception.image_conv import ImageError, camera_from_info, msg_to_gray
from ca3p_perception.pipeline import PerceptionConfig
from ca3p_perception.pose import camera_pose_from_spec

from ca3p_msgs_py import names

from .replay import _strip_ros_args


class _Frames:
    """Collects the intrinsics and grey frames (rclpy callbacks; problems are kept, never raised)."""

    def __init__(self, wanted: int):
        self.wanted, self.info, self.grays, self.problem, self.images_before_info = wanted, None, [], "", 0

    def on_info(self, msg) -> None:
        try:
            self.info = (*camera_from_info(msg.k, msg.d, msg.width, msg.height), int(msg.width), int(msg.height),
                         msg.header.frame_id)
        except ImageError as exc:
            self.problem = f"CameraInfo: {exc}"

    def on_image(self, msg) -> None:
        if self.info is None:
            self.images_before_info += 1
            return
        if len(self.grays) < self.wanted:
            try:
                self.grays.append(msg_to_gray(msg))
            except ImageError as exc:
                self.problem = f"image: {exc}"


def collect(image_topic: str, info_topic: str, frames: int, timeout: float, argv: list[str] | None = None) -> _Frames:
    """Spin a node until ``frames`` images after the first CameraInfo, or ``timeout`` wall seconds
    (``argv``: the command line, for its ``--ros-args``: remaps, namespace)."""
    import rclpy
    from ca3p_msgs_py.ros.qos import qos_for
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import CameraInfo, Image

    got = _Frames(frames)
    context = rclpy.Context()
    rclpy.init(args=argv, context=context)
    try:
        node = rclpy.create_node("ca3p_calibrate", context=context)
        node.create_subscription(CameraInfo, info_topic, got.on_info, qos_for(names.CAMERA_INFO))
        node.create_subscription(Image, image_topic, got.on_image, qos_for(names.CAMERA_IMAGE))
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        end = time.monotonic() + timeout
        while time.monotonic() < end and len(got.grays) < frames and not got.problem:
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return got


def main(argv=None) -> int:
    argv = sys.argv if argv is None else ["ca3p-calibrate", *argv]
    ap = argparse.ArgumentParser(prog="ca3p-calibrate", description=__doc__.split("\n\n")[0],
                                 epilog="--ros-args ... (remaps, namespace) go to the node")
    ap.add_argument("--out", required=True, help="YAML file to write the camera block to")
    ap.add_argument("--frames", type=int, default=30, help="images to average (default 30)")
    ap.add_argument("--timeout", type=float, default=30.0, help="wall s to wait for them (default 30)")
    ap.add_argument("--image-topic", default=names.CAMERA_IMAGE)
    ap.add_argument("--camera-info-topic", default=names.CAMERA_INFO)
    ap.add_argument("--tabletop", default="", help="tabletop file with the reference markers (default: the active one)")
    ap.add_argument("--marker-thickness", type=float, default=PerceptionConfig.marker_thickness,
                    help="the markers' face above the table, m (default %(default)s, perception's marker_thickness)")
    args = ap.parse_args(_strip_ros_args(argv)[1:])
    if args.frames < 1 or not args.timeout > 0 or not 0.0 <= args.marker_thickness < 0.05:
        print(f"ca3p-calibrate: --frames must be >= 1, --timeout > 0 and --marker-thickness in [0, 0.05) m "
              f"(got {args.frames}, {args.timeout}, {args.marker_thickness})", file=sys.stderr)
        return 2
    try:
        tabletop = load_tabletop(args.tabletop or None)
    except (OSError, ValueError) as exc:
        print(f"ca3p-calibrate: --tabletop: {exc}", file=sys.stderr)
        return 2
    got = collect(args.image_topic, args.camera_info_topic, args.frames, args.timeout, argv)
    if got.problem:
        print(f"ca3p-calibrate: bad input on the camera topics: {got.problem}", file=sys.stderr)
        return 2
    if got.info is None:
        print(f"ca3p-calibrate: no CameraInfo on {args.camera_info_topic} within {args.timeout:g} s "
              f"({got.images_before_info} images on {args.image_topic})", file=sys.stderr)
        return 2
    if len(got.grays) < args.frames:
        print(f"ca3p-calibrate: {len(got.grays)} of {args.frames} images on {args.image_topic} within "
              f"{args.timeout:g} s", file=sys.stderr)
        return 2
    K, D, width, height, frame_id = got.info
    cal = CameraCalibrator(tabletop, K, D, args.marker_thickness)
    for g in got.grays:
        cal.add(g)
    try:
        res = cal.result()
    except CalibrationError as exc:
        print(f"ca3p-calibrate: {exc}", file=sys.stderr)
        return 2
    cam = camera_yaml(res.T_world_optical, K, width, height, frame_id or tabletop.camera.frame_id)
    dpos, drot = pose_difference(res.T_world_optical, camera_pose_from_spec(tabletop.camera))
    seen = ", ".join(f"{i}: {n}" for i, n in res.marker_frames.items())
    summary = (f"{res.frames_used}/{res.frames} frames, mean reprojection error {res.reprojection_px:.3f} px, "
               f"per-frame spread {res.spread_mm:.2f} mm; reference markers seen (id: frames) {seen}")
    text = (f"# ca3p-calibrate: camera pose in world from the reference markers; {summary}\n"
            f"# the camera's distortion ({', '.join(f'{v:.4g}' for v in D) or 'none'}) stays in its CameraInfo\n"
            + yaml.safe_dump({"camera": cam}, sort_keys=False))
    Path(args.out).write_text(text)
    print(f"ca3p-calibrate: {summary}")
    print(f"  position {cam['position']} m, look_at {cam['look_at']} m, roll {cam['roll']:.5f} rad")
    print(f"  {dpos:.2f} mm and {drot:.3f} deg from the camera of {args.tabletop or 'the active tabletop file'}")
    print(f"  written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
